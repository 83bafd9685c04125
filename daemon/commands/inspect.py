"""``helideck inspect navdata|video FILE``: decode recorded AR.Drone 2.0 bytes and print them as JSON.

For checking captures from a real drone (or the simulator) on the bench:
``navdata`` prints one object for one navdata packet; ``video`` prints one
object per PaVE frame and a final summary, optionally saving the decoded
pictures as PNG files.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from daemon.errors import CommandError
from drivers.ardrone2.errors import NavdataError
from drivers.ardrone2.navdata import CtrlState, Navdata, RawMeasuresOption, parse_navdata
from drivers.ardrone2.pave import FrameType, PaveFramer
from drivers.ardrone2.video import H264Decoder


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("inspect", help="decode recorded navdata or PaVE video bytes and print JSON")
    kinds = parser.add_subparsers(dest="inspect_kind", required=True, metavar="KIND")
    navdata = kinds.add_parser("navdata", help="one navdata packet (UDP 5554 payload)")
    navdata.add_argument("file", type=Path)
    navdata.add_argument("--json", action="store_true", help="one compact JSON object (default: indented)")
    navdata.set_defaults(func=_inspect_navdata)
    video = kinds.add_parser("video", help="a PaVE/H.264 byte stream (TCP 5555)")
    video.add_argument("file", type=Path)
    video.add_argument("--json", action="store_true", help="one compact JSON object per line")
    video.add_argument("--save-frames", type=Path, metavar="DIR", help="write each decoded picture as DIR/frame_<number>.png")
    video.set_defaults(func=_inspect_video)


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as error:
        raise CommandError(f"cannot read {path}: {error.strerror or error}") from None


def _dump(obj: dict, compact: bool) -> None:
    print(json.dumps(obj, separators=(",", ":")) if compact else json.dumps(obj, indent=2))


def navdata_summary(nav: Navdata) -> dict:
    """The JSON shape of ``inspect navdata``: drone units converted to SI, angles in degrees at this edge."""
    summary: dict = {
        "sequence": nav.sequence,
        "state": int(nav.state),
        "state_flags": nav.state.names(),
        "vision_flag": nav.vision_flag,
        "checksum_ok": True,  # a packet failing its checksum is reported as an error instead
        "checksum": nav.checksum,
        "options": list(nav.options),
        "time_s": nav.time_s,
        "demo": None,
        "flu": None,
        "raw_measures": None,
    }
    demo = nav.demo
    if demo is not None:
        major = demo.major_state
        summary["demo"] = {
            "ctrl_state": CtrlState(major).name if major in CtrlState._value2member_map_ else f"UNKNOWN_{major}",
            "fly_state": demo.minor_state,
            "battery_percent": demo.vbat_flying_percentage,
            "theta_deg": demo.theta / 1000.0,
            "phi_deg": demo.phi / 1000.0,
            "psi_deg": demo.psi / 1000.0,
            "altitude_m": demo.altitude / 1000.0,
            "vx_mps": demo.vx / 1000.0,
            "vy_mps": demo.vy / 1000.0,
            "vz_mps": demo.vz / 1000.0,
        }
    if nav.flu is not None:
        flu = nav.flu
        summary["flu"] = {
            "roll_deg": math.degrees(flu.roll),
            "pitch_deg": math.degrees(flu.pitch),
            "yaw_deg": math.degrees(flu.yaw),
            "vx_mps": flu.vx,
            "vy_mps": flu.vy,
            "vz_mps": flu.vz,
            "altitude_m": flu.altitude,
        }
    raw = nav.options.get("raw_measures")
    if isinstance(raw, RawMeasuresOption):
        summary["raw_measures"] = {
            "accelerometers": list(raw.raw_accs),
            "gyroscopes": list(raw.raw_gyros),
            "battery_mv": raw.vbat_raw,
        }
    return summary


def _inspect_navdata(args: argparse.Namespace) -> int:
    data = _read(args.file)
    try:
        nav = parse_navdata(data)
    except NavdataError as error:
        raise CommandError(f"{args.file}: not a valid navdata packet: {error}") from None
    _dump(navdata_summary(nav), args.json)
    return 0


def _inspect_video(args: argparse.Namespace) -> int:
    data = _read(args.file)
    if args.save_frames is not None:
        try:
            args.save_frames.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise CommandError(f"cannot create {args.save_frames}: {error.strerror or error}") from None
    framer = PaveFramer()
    decoder = H264Decoder()
    frames = framer.feed(data)
    if not frames:
        raise CommandError(f"{args.file}: no complete PaVE frame in {len(data)} bytes")
    decoded = 0
    for frame in frames:
        pictures = decoder.decode(frame)
        header = frame.header
        if pictures and args.save_frames is not None:
            import cv2

            for picture in pictures:
                target = args.save_frames / f"frame_{picture.frame_number}.png"
                if not cv2.imwrite(str(target), picture.image):
                    raise CommandError(f"cannot write {target}")
        decoded += bool(pictures)
        _dump(
            {
                "frame_number": header.frame_number,
                "frame_type": FrameType(header.frame_type).name if header.frame_type in FrameType._value2member_map_ else header.frame_type,
                "header_size": header.header_size,
                "payload_size": header.payload_size,
                "display_width": header.display_width,
                "display_height": header.display_height,
                "timestamp_ms": header.timestamp_ms,
                "decoded": bool(pictures),
            },
            args.json,
        )
    _dump(
        {
            "frames": len(frames),
            "decoded": decoded,
            "skipped_before_key_frame": decoder.stats.skipped_before_key,
            "decode_errors": decoder.stats.errors,
            "garbage_bytes": framer.stats.garbage_bytes,
            "trailing_bytes": framer.buffered,
        },
        args.json,
    )
    return 0
