"""AR.Drone 2.0 driver: PaVE framing + H.264 decode of pave.bin, navdata parse, AT encode.

Decoding ``pave.bin`` end to end (bytes → PaVE frames → PyAV → BGR arrays)
must cost at most 2 ms per frame; the figure is the median over several
passes, each with a fresh framer and decoder so codec start-up is included.
Wall and CPU time are both printed; the target is judged on CPU time, which
other processes on a busy machine do not inflate.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from daemon.errors import CommandError
from drivers.ardrone2 import at
from drivers.ardrone2.navdata import CtrlState, FluState, TimeOption, demo_from_flu, encode_navdata, parse_navdata
from drivers.ardrone2.pave import PaveFramer
from drivers.ardrone2.video import H264Decoder

TARGET_MS_PER_FRAME = 2.0


def _default_fixtures() -> Path:
    shared = os.environ.get("HELIDECK_SHARED")
    base = Path(shared) if shared else Path(__file__).resolve().parents[2].parent / "shared"
    return base / "fixtures" / "ardrone2"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fixtures", type=Path, default=_default_fixtures(), help="folder with navdata.bin and pave.bin")
    parser.add_argument("--passes", type=int, default=15, help="passes over pave.bin (median reported)")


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


def _per_call(function, repeat: int) -> float:
    start = time.perf_counter()
    for _ in range(repeat):
        function()
    return (time.perf_counter() - start) / repeat


def run(args: argparse.Namespace) -> dict:
    if args.passes < 1:
        raise CommandError("--passes must be at least 1")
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

    return {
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
