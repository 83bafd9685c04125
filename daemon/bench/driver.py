"""AR.Drone 2.0 driver: PaVE framing + H.264 decode of pave.bin, navdata parse, AT encode.

Decoding ``pave.bin`` end to end (bytes → PaVE frames → PyAV → BGR arrays)
must cost at most 2 ms per frame; the figure is the median over several
passes, each with a fresh framer and decoder so codec start-up is included.
Wall and CPU time are both printed; the target is judged on CPU time, which
other processes on a busy machine do not inflate.

The ``loop_*`` figures stream ``pave.bin`` (repeated) over loopback TCP
through the driver's receiving path while a 1 ms ticker measures how late
the event loop runs, once with the driver's decoder thread and once with
decoding inline on the loop (the old way, kept here as the reference). A
stall there is time an emergency stop would wait. Both are measured idle and
again beside ``--load`` busy processes, as on a drone laptop that also runs
vision and the console.

The ``keepalive_*`` figures are the keep-alive's rate on the wire: the
driver connected to the built-in simulator (its own process) through an
out-of-process tap that timestamps every REF datagram in the kernel, for
``--keepalive-s`` seconds, idle and beside ``--load`` busy processes:
the mean rate, the slowest one-second window and the longest gap (the
drone's watchdog trips after 2 s without commands).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from daemon.errors import CommandError
from drivers.ardrone2 import at
from drivers.ardrone2.navdata import CtrlState, FluState, TimeOption, demo_from_flu, encode_navdata, parse_navdata
from drivers.ardrone2.pave import PaveFramer
from drivers.ardrone2.pave import PaveFrame
from drivers.ardrone2.video import H264Decoder, ThreadedDecoder, VideoFrame, receive_pictures

TARGET_MS_PER_FRAME = 2.0


def _default_fixtures() -> Path:
    shared = os.environ.get("HELIDECK_SHARED")
    base = Path(shared) if shared else Path(__file__).resolve().parents[2].parent / "shared"
    return base / "fixtures" / "ardrone2"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fixtures", type=Path, default=_default_fixtures(), help="folder with navdata.bin and pave.bin")
    parser.add_argument("--passes", type=int, default=15, help="passes over pave.bin (median reported)")
    parser.add_argument("--stream-repeats", type=int, default=10, help="copies of pave.bin streamed for the loop-stall figures")
    parser.add_argument("--load", type=int, default=2, help="busy processes running beside the loaded loop-stall and keep-alive figures (0: skip them)")
    parser.add_argument("--keepalive-s", type=float, default=5.0, help="seconds of keep-alive timed on the wire, per load (0: skip)")


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as error:
        raise CommandError(f"cannot read fixture {path}: {error.strerror or error}") from None


def _video_pass(data: bytes, chunk: int = 1460) -> tuple[float, float, int, int]:
    """One end-to-end pass in TCP-sized pieces; returns (wall s, CPU s, frames framed, frames decoded)."""
    start = time.perf_counter()
    cpu_start = time.process_time()
    framer = PaveFramer()
    decoder = H264Decoder()
    decoded = 0
    for offset in range(0, len(data), chunk):
        for frame in framer.feed(data[offset:offset + chunk]):
            decoded += len(decoder.decode(frame))
    return time.perf_counter() - start, time.process_time() - cpu_start, framer.stats.frames, decoded


class _InlineDecoder:
    """Reference only: decoding on the event loop, yielding between frames (the driver no longer does this)."""

    def __init__(self) -> None:
        self.decoder = H264Decoder()

    async def decode(self, frame: PaveFrame, received_at: float) -> list[VideoFrame]:
        pictures = self.decoder.decode(frame, received_at)
        await asyncio.sleep(0)
        return pictures


async def _loop_stalls(stream: bytes, threaded: bool, chunk: int = 1460) -> dict:
    """Stream over loopback TCP into receive_pictures; the ticker's lateness is the loop's stall."""

    async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        for offset in range(0, len(stream), chunk):
            writer.write(stream[offset:offset + chunk])
            await writer.drain()
        writer.close()

    lags: list[float] = []

    async def ticker() -> None:
        while True:
            start = time.perf_counter()
            await asyncio.sleep(0.001)
            lags.append(time.perf_counter() - start - 0.001)

    server = await asyncio.start_server(serve, "127.0.0.1", 0)
    decoder = ThreadedDecoder(H264Decoder()) if threaded else _InlineDecoder()
    try:
        reader, writer = await asyncio.open_connection("127.0.0.1", server.sockets[0].getsockname()[1])
        tick = asyncio.create_task(ticker())
        start = time.perf_counter()
        pictures = 0
        async for _picture in receive_pictures(reader, PaveFramer(), decoder):
            pictures += 1
        elapsed = time.perf_counter() - start
        tick.cancel()
        writer.close()
    finally:
        server.close()
        if isinstance(decoder, ThreadedDecoder):
            await decoder.close()
    lags.sort()
    return {
        "pictures": pictures,
        "ms_per_picture": round(elapsed / max(pictures, 1) * 1000.0, 3),
        "stall_ms_max": round(max(lags) * 1000.0, 2) if lags else None,
        "stall_ms_p99": round(lags[int(0.99 * (len(lags) - 1))] * 1000.0, 2) if lags else None,
    }


def _loop_figures(stream: bytes, prefix: str) -> dict:
    threaded = asyncio.run(_loop_stalls(stream, threaded=True))
    inline = asyncio.run(_loop_stalls(stream, threaded=False))
    return {
        f"{prefix}loop_stall_ms_max_threaded": threaded["stall_ms_max"],
        f"{prefix}loop_stall_ms_p99_threaded": threaded["stall_ms_p99"],
        f"{prefix}loop_stall_ms_max_inline_reference": inline["stall_ms_max"],
        f"{prefix}loop_stall_ms_p99_inline_reference": inline["stall_ms_p99"],
        f"{prefix}loop_stall_p99_ratio_inline_over_threaded": round(inline["stall_ms_p99"] / max(threaded["stall_ms_p99"], 1e-3), 2),
        f"{prefix}loop_stream_pictures": threaded["pictures"],
        f"{prefix}loop_stream_ms_per_picture_threaded": threaded["ms_per_picture"],
        f"{prefix}loop_stream_ms_per_picture_inline_reference": inline["ms_per_picture"],
    }


async def _keepalive_on_the_wire(settings, config_path: str | None, seconds: float) -> list[float]:  # noqa: ANN001 - daemon.settings.Settings
    """Kernel arrival times of the driver's REF datagrams at the simulator over ``seconds``."""
    from daemon.bench.at_probe import AtProbe
    from daemon.sim_process import SimulatorProcess
    from drivers.ardrone2.drone import Drone

    async with SimulatorProcess(config_path) as sim:
        with AtProbe(("127.0.0.1", sim.ports.at), every_ref=True) as probe:
            async with Drone(settings.driver, host="127.0.0.1", ports=sim.ports.model_copy(update={"at": probe.port})):
                start = time.monotonic()
                await asyncio.sleep(seconds)
                end = time.monotonic()
            await asyncio.sleep(0.2)  # the last reports cross the pipe
            return [t for t in probe.ref_times() if start <= t <= end]


def _keepalive_figures(refs: list[float], prefix: str) -> dict:
    if len(refs) < 2:
        return {f"{prefix}keepalive_hz": 0.0}
    span = refs[-1] - refs[0]
    windows = [sum(1 for t in refs if refs[0] + s <= t < refs[0] + s + 1.0) for s in range(int(span))]
    return {
        f"{prefix}keepalive_hz": round((len(refs) - 1) / span, 2),
        f"{prefix}keepalive_min_per_second": min(windows, default=None),
        f"{prefix}keepalive_gap_ms_max": round(max(b - a for a, b in zip(refs, refs[1:])) * 1000.0, 1),
    }


def _per_call(function, repeat: int) -> float:
    start = time.perf_counter()
    for _ in range(repeat):
        function()
    return (time.perf_counter() - start) / repeat


def run(args: argparse.Namespace) -> dict:
    if args.passes < 1:
        raise CommandError("--passes must be at least 1")
    if not 1 <= args.stream_repeats <= 1000:
        raise CommandError("--stream-repeats must be in 1..1000")
    if not 0 <= args.load <= 64:
        raise CommandError("--load must be in 0..64")
    if not 0 <= args.keepalive_s <= 600:
        raise CommandError("--keepalive-s must be in 0..600")
    pave = _read(args.fixtures / "pave.bin")
    navdata = _read(args.fixtures / "navdata.bin")

    _video_pass(pave)  # warm-up: imports, codec tables
    passes = [_video_pass(pave) for _ in range(args.passes)]
    seconds = [p[0] for p in passes]
    cpu_seconds = [p[1] for p in passes]
    frames, decoded = passes[0][2], passes[0][3]
    median_s = statistics.median(seconds)
    ms_per_frame = median_s / frames * 1000.0
    cpu_ms_per_frame = statistics.median(cpu_seconds) / frames * 1000.0
    ms_per_decoded = median_s / decoded * 1000.0 if decoded else None

    framer_only = statistics.median(
        _per_call(lambda: PaveFramer().feed(pave), 1) for _ in range(args.passes)
    ) / frames * 1000.0

    full_parse_us = _per_call(lambda: parse_navdata(navdata), 2000) * 1e6
    demo_packet = encode_navdata(
        0x800, 1, [demo_from_flu(FluState(0.1, 0.0, 0.5, 0.2, 0.0, 0.0, 1.0), CtrlState.HOVERING, 80), TimeOption(TimeOption.pack_time(3.5))]
    )
    demo_parse_us = _per_call(lambda: parse_navdata(demo_packet), 5000) * 1e6

    encoder = at.AtEncoder()
    count = 20000
    start = time.perf_counter()
    commands = [encoder.pcmd(*at.pcmd_from_flu(0.1, -0.2, 0.3, -0.4)) for _ in range(count)]
    datagrams = at.batch(commands)
    encode_s = time.perf_counter() - start
    start = time.perf_counter()
    for datagram in datagrams:
        at.parse_at_datagram(datagram)
    parse_s = time.perf_counter() - start

    from daemon.settings import load_settings

    config_path = getattr(args, "config", None)
    settings = load_settings(config_path) if args.keepalive_s > 0 else None
    stream = pave * args.stream_repeats
    loop_figures = _loop_figures(stream, "")
    if settings is not None:
        loop_figures.update(_keepalive_figures(asyncio.run(_keepalive_on_the_wire(settings, config_path, args.keepalive_s)), ""))
    if args.load:
        burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.load)]
        try:
            loop_figures.update(_loop_figures(stream, "loaded_"))
            if settings is not None:
                loop_figures.update(_keepalive_figures(asyncio.run(_keepalive_on_the_wire(settings, config_path, args.keepalive_s)), "loaded_"))
        finally:
            for burner in burners:
                burner.kill()
                burner.wait()

    return {
        **loop_figures,
        "loop_load_processes": args.load,
        "pave_frames": frames,
        "pave_decoded": decoded,
        "video_ms_per_frame": round(ms_per_frame, 3),
        "video_cpu_ms_per_frame": round(cpu_ms_per_frame, 3),
        "video_ms_per_decoded_frame": round(ms_per_decoded, 3) if ms_per_decoded else None,
        "video_ms_per_frame_min": round(min(seconds) / frames * 1000.0, 3),
        "video_ms_per_frame_max": round(max(seconds) / frames * 1000.0, 3),
        "video_target_ms_per_frame": TARGET_MS_PER_FRAME,
        # judged on CPU time: on a shared machine wall time also counts other processes' turns
        "video_within_target": cpu_ms_per_frame <= TARGET_MS_PER_FRAME,
        "framing_ms_per_frame": round(framer_only, 4),
        "framing_share_of_decode": round(framer_only / ms_per_frame, 4),
        "navdata_full_parse_us": round(full_parse_us, 2),
        "navdata_demo_parse_us": round(demo_parse_us, 2),
        "navdata_full_packet_bytes": len(navdata),
        "at_pcmd_encode_per_s": round(count / encode_s),
        "at_parse_commands_per_s": round(count / parse_s),
        "at_datagrams": len(datagrams),
        "passes": args.passes,
    }
