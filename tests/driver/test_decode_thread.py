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
from tests.driver.peer import FakeDrone

pytestmark = pytest.mark.timeout(60)

SLOW_DECODE_S = 0.15


@pytest.fixture(scope="module")
def driver_settings():
    data = tomllib.loads((REPO / "config.toml").read_text(encoding="utf-8"))
    return DriverSettings.model_validate(data["driver"])


def _slow(decoder: H264Decoder, threads: list[int]) -> None:
    real = decoder.decode

    def decode(frame, received_at=0.0):  # noqa: ANN001, ANN202
        threads.append(threading.get_ident())
        time.sleep(SLOW_DECODE_S)
        return real(frame, received_at)

    decoder.decode = decode  # type: ignore[method-assign]


def _decoder_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("ardrone2-h264") and t.is_alive()]


async def test_slow_decoding_does_not_delay_keepalive_or_emergency(driver_settings, fixtures_dir):
    video = (fixtures_dir / "pave.bin").read_bytes()
    threads: list[int] = []
    async with FakeDrone(video_bytes=video) as peer, Drone(driver_settings, host="127.0.0.1", ports=peer.ports) as drone:
        _slow(drone.decoder, threads)
        frames = []
        async for frame in drone.video():
            frames.append(frame)
            if len(frames) == 4:
                break
        assert threads and threading.get_ident() not in threads, "decoding ran on the event loop's thread"
        numbers = [f.frame_number for f in frames]
        assert numbers == sorted(set(numbers)), f"pictures out of order: {numbers}"
        # Decoding goes on behind this; the keep-alive at 30 Hz must not pause for a 150 ms frame.
        start = time.perf_counter()
        await asyncio.sleep(0.6)
        refs = [t for t, c in peer.commands() if isinstance(c, at.Ref) and t >= start]
        gaps = [b - a for a, b in zip(refs, refs[1:])]
        assert refs and max(gaps) < 0.1, f"keep-alive paused {max(gaps) * 1000:.0f} ms while a frame decoded"
        called = time.perf_counter()
        await drone.emergency()
        assert time.perf_counter() - called < 0.05
    await asyncio.sleep(0.2)
    assert not _decoder_threads(), "the decoder thread outlived the driver"


async def test_cancelled_decode_finishes_on_the_thread_and_close_waits_for_it(fixtures_dir):
    framer = PaveFramer()
    frames = framer.feed((fixtures_dir / "pave.bin").read_bytes())
    threads: list[int] = []
    decoder = H264Decoder()
    _slow(decoder, threads)
    worker = ThreadedDecoder(decoder)
    task = asyncio.create_task(worker.decode(frames[0], 1.0))
    await asyncio.sleep(0.03)
    lag_start = time.perf_counter()
    await asyncio.sleep(0.01)
    assert time.perf_counter() - lag_start < 0.05, "the loop waited for the decoder"
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    closed_at = time.perf_counter()
    await worker.close()
    assert decoder.stats.skipped_before_key == 1, "the frame in hand was finished before close() returned"
    assert time.perf_counter() - closed_at < SLOW_DECODE_S + 0.1
    await worker.close()  # idempotent
