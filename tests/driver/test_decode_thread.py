"""H.264 decoding runs on the driver's own worker thread: a slow frame never holds up the event loop.

"Slow" is made real by a decoder that takes 150 ms per frame (a loaded
machine; ``time.sleep`` releases the GIL as PyAV does while decoding):
the keep-alive and an emergency stop must carry on regardless.
"""

from __future__ import annotations

import asyncio
import threading
import time
import tomllib

import pytest

from drivers.ardrone2 import at
from drivers.ardrone2.drone import Drone
from drivers.ardrone2.pave import PaveFramer
from drivers.ardrone2.settings import DriverSettings
from drivers.ardrone2.video import H264Decoder, ThreadedDecoder
from tests.conftest import REPO
from tests.driver.peer import FakeDrone, sent_by_the_call
from tests.metronome import Metronome

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(60)]

SLOW_DECODE_S = 0.15


@pytest.fixture(scope="module")
def driver_settings():
    data = tomllib.loads((REPO / "config.toml").read_text(encoding="utf-8"))
    return DriverSettings.model_validate(data["driver"])


def _slow(decoder: H264Decoder, threads: list[int], intervals: list[tuple[float, float]] | None = None) -> None:
    real = decoder.decode

    def decode(frame, received_at=0.0):  # noqa: ANN001, ANN202
        threads.append(threading.get_ident())
        started = time.perf_counter()
        time.sleep(SLOW_DECODE_S)
        if intervals is not None:
            intervals.append((started, time.perf_counter()))
        return real(frame, received_at)

    decoder.decode = decode  # type: ignore[method-assign]


def _decoder_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("ardrone2-h264") and t.is_alive()]


async def test_slow_decoding_does_not_delay_keepalive_or_emergency(driver_settings, fixtures_dir):
    video = (fixtures_dir / "pave.bin").read_bytes()
    threads: list[int] = []
    intervals: list[tuple[float, float]] = []
    async with FakeDrone(video_bytes=video) as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone, \
            Metronome(0.01) as beat:
        _slow(drone.decoder, threads, intervals)
        frames = []
        async for frame in drone.video():
            frames.append(frame)
            if len(frames) == 4:
                break
        assert threads and threading.get_ident() not in threads, "decoding ran on the event loop's thread"
        numbers = [f.frame_number for f in frames]
        assert numbers == sorted(set(numbers)), f"pictures out of order: {numbers}"
        # Decoding goes on behind this. A decoder on the loop would block it for every 150 ms frame, so not one
        # beat of a 10 ms metronome, nor one keep-alive, could fall inside a decode; however loaded the machine,
        # the loop runs during them (600 ms of decoding in all).
        ticks = drone.stats.keepalive_ticks
        await peer.datagrams(drone.stats.datagrams_sent, drone.stats.datagrams_sent + 3)  # three more keep-alives
        assert drone.stats.keepalive_ticks > ticks
        assert sum(beat.ticks_between(a, b) for a, b in intervals) > 0, "the event loop stood still while frames decoded"
        assert any(a <= t <= b for t, c in peer.commands() if isinstance(c, at.Ref) for a, b in intervals), "no keep-alive while a frame decoded"
        # The stop goes out during the call, not after the frame in hand (nor at a later keep-alive tick).
        assert any(isinstance(c, at.Ref) and c.emergency for c in await sent_by_the_call(drone, peer, drone.emergency))
    await asyncio.sleep(0.2)
    assert not _decoder_threads(), "the decoder thread outlived the driver"


async def test_cancelled_decode_finishes_on_the_thread_and_close_waits_for_it(fixtures_dir):
    framer = PaveFramer()
    frames = framer.feed((fixtures_dir / "pave.bin").read_bytes())
    threads: list[int] = []
    intervals: list[tuple[float, float]] = []
    decoder = H264Decoder()
    _slow(decoder, threads, intervals)
    worker = ThreadedDecoder(decoder)
    async with Metronome(0.01) as beat:
        task = asyncio.create_task(worker.decode(frames[0], 1.0))
        await asyncio.sleep(0.03)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
        await worker.close()
    assert decoder.stats.skipped_before_key == 1, "the frame in hand was finished before close() returned"
    assert len(threads) == 1 and threading.get_ident() not in threads, "one decode, on the decoder's thread"
    # The loop kept beating while that frame decoded (on the loop, not one beat could fall inside it).
    assert beat.ticks_between(*intervals[0]) > 0, "the loop waited for the decoder"
    await worker.close()  # idempotent
