"""``helideck calibrate``: chessboard calibration of the bottom camera into a ``[cameras.NAME]`` profile.

Pictures come from image files, a recording (``--video``) or the live
stream (``--drone HOST``). Each one is reported as it is processed (found
or not, kept or a near-duplicate, which parts of the image still lack
corners); at the end the reprojection error is printed and the intrinsics
and distortion are written into the configuration, keeping the profile's
mounting (offset, rotation) and every comment of the file.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import re
import sys
from collections.abc import Iterable
from pathlib import Path

from daemon.errors import CommandError
from daemon.field.config_edit import write_table
from daemon.field.sources import Picture, drone_pictures, image_files, video_file
from daemon.settings import default_config_path, load_settings
from estimation.calibration import BoardSpec, CalibrationError, CalibrationResult, ViewCollector, calibrate, find_board

DEFAULT_PROFILE = "ardrone2-bottom"
PROFILE_NAME = re.compile(r"^[A-Za-z0-9_-]{1,40}$")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("calibrate", help="calibrate the bottom camera from chessboard views; save a camera profile")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--drone", metavar="HOST", help="read the live bottom-camera stream of the drone at HOST")
    source.add_argument("--video", metavar="FILE", help="read a recording (raw PaVE bytes or any video file)")
    parser.add_argument("images", nargs="*", metavar="IMAGE", help="image files showing the chessboard")
    parser.add_argument("--board", default="9x6", help="inner corners as COLUMNSxROWS (default 9x6)")
    parser.add_argument("--square-mm", type=float, default=25.0, help="side of one square in mm (default 25)")
    parser.add_argument("--profile", default=DEFAULT_PROFILE, help=f"camera profile to write (default {DEFAULT_PROFILE})")
    parser.add_argument("--base", default=None,
                        help="profile whose mounting (offset, rotation) a new profile copies (default: --profile if it exists, else ardrone2-bottom)")
    parser.add_argument("--min-views", type=int, default=8, help="views needed before solving (default 8)")
    parser.add_argument("--max-views", type=int, default=40, help="views kept at most (default 40)")
    parser.add_argument("--every", type=int, default=3, help="video: look at every N-th frame (default 3)")
    parser.add_argument("--seconds", type=float, default=60.0, help="--drone: how long to collect (default 60)")
    parser.add_argument("--dry-run", action="store_true", help="print the result without writing the configuration")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
    parser.set_defaults(func=run)


def _pictures(args: argparse.Namespace) -> Iterable[Picture]:
    if args.video:
        return video_file(args.video, max(1, args.every))
    if not args.images:
        raise CommandError("give chessboard IMAGE files, --video FILE or --drone HOST")
    return image_files(args.images)


def _for_each_picture(args: argparse.Namespace, handle) -> None:
    """Call ``handle(picture) -> stop?`` on each picture as it arrives (a live stream is never buffered whole)."""
    if args.drone:
        async def consume() -> None:
            pictures = drone_pictures(args.drone, args.config, args.seconds, max(1, args.every))
            try:
                async for picture in pictures:
                    if handle(picture):
                        return
            finally:
                await pictures.aclose()

        asyncio.run(consume())
        return
    for picture in _pictures(args):
        if handle(picture):
            return


class _Session:
    """The views collected so far and the progress line printed for each picture."""

    def __init__(self, board: BoardSpec, args: argparse.Namespace, min_motion: float, quiet: bool) -> None:
        self.board, self.args, self.min_motion, self.quiet = board, args, min_motion, quiet
        self.collector: ViewCollector | None = None
        self.seen = self.found = 0

    def handle(self, picture: Picture) -> bool:
        """Look for the board in one picture; True once enough views are kept."""
        self.seen += 1
        height, width = picture.image.shape[:2]
        if self.collector is None:
            self.collector = ViewCollector(self.board, width, height, max_views=self.args.max_views, min_motion=self.min_motion)
        collector = self.collector
        if (width, height) != (collector.width, collector.height):
            raise CommandError(
                f"{picture.label}: {width}×{height} differs from the first picture's {collector.width}×{collector.height}; "
                "calibrate one resolution at a time")
        corners = find_board(picture.image, self.board)
        if corners is None:
            status = "no board"
        else:
            self.found += 1
            status = "kept" if collector.offer(corners) else "near-duplicate, skipped"
        if not self.quiet or corners is not None:  # a video's boardless frames would drown the progress
            print(f"[{self.seen}] {picture.label}: {status}; views {len(collector.views)}/{self.args.min_views}+ — "
                  f"{collector.coverage.report()}", file=sys.stderr)
        if len(collector.views) >= self.args.max_views:
            print(f"kept {self.args.max_views} views; stopping", file=sys.stderr)
            return True
        return False


def run(args: argparse.Namespace) -> int:
    try:
        board = BoardSpec.parse(args.board, args.square_mm)
    except CalibrationError as error:
        raise CommandError(str(error)) from None
    if not PROFILE_NAME.match(args.profile):
        raise CommandError(f"--profile {args.profile!r}: a profile name is 1-40 letters, digits, '-' or '_'")
    if not 0.0 < args.seconds <= 600.0:
        raise CommandError(f"--seconds {args.seconds:g}: give a duration between 0 and 600 s")
    if args.every < 1:
        raise CommandError(f"--every {args.every}: look at every N-th frame with N ≥ 1")
    if args.min_views < 3:
        raise CommandError(f"--min-views {args.min_views}: at least 3 views are needed to solve for distortion")
    if args.max_views < args.min_views:
        raise CommandError(f"--max-views {args.max_views} must not be below --min-views {args.min_views}")
    config_path = Path(args.config) if args.config else default_config_path()  # saved into; created if missing
    settings = load_settings(args.config)
    base_name = args.base or (args.profile if args.profile in settings.cameras else DEFAULT_PROFILE)
    base = settings.camera(base_name)

    log = sys.stderr
    # Views of a still image set are all deliberate; only a video repeats itself.
    session = _Session(board, args, min_motion=0.03 if (args.video or args.drone) else 0.002, quiet=bool(args.video or args.drone))
    _for_each_picture(args, session.handle)
    collector, seen, found = session.collector, session.seen, session.found
    if collector is None:
        raise CommandError("no pictures to calibrate from")
    try:
        result = calibrate(board, collector.views, (collector.width, collector.height),
                           min_views=args.min_views, coverage=collector.coverage)
    except CalibrationError as error:
        raise CommandError(f"{error} (looked at {seen} picture(s), board found in {found})") from None
    if (collector.width, collector.height) != (base.width, base.height):
        print(f"note: pictures are {collector.width}×{collector.height}, profile {base_name!r} was "
              f"{base.width}×{base.height}; the profile takes the pictures' size", file=log)

    summary = _summary(result, args.profile, seen, found, collector.coverage.missing())
    print(f"reprojection error {result.rms_px:.3f} px RMS over {result.views_used} views"
          f"{f' ({result.views_rejected} outlier view(s) dropped)' if result.views_rejected else ''}; "
          f"fx={result.fx:.2f}±{result.std_px[0]:.2f} fy={result.fy:.2f}±{result.std_px[1]:.2f} "
          f"cx={result.cx:.2f}±{result.std_px[2]:.2f} cy={result.cy:.2f}±{result.std_px[3]:.2f} px "
          f"k=({', '.join(f'{c:.5f}' for c in result.distortion)})", file=log)
    if collector.coverage.missing():
        print(f"warning: {collector.coverage.report()}; distortion there is extrapolated", file=log)
    if result.rms_px > 1.0:
        print("warning: reprojection error above 1 px: blurred or badly lit views; retake them", file=log)
    if not args.dry_run:
        values = {"width": result.width, "height": result.height, "fx": round(result.fx, 4), "fy": round(result.fy, 4),
                  "cx": round(result.cx, 4), "cy": round(result.cy, 4),
                  "distortion": [round(c, 7) for c in result.distortion]}
        if args.profile not in settings.cameras:
            values["offset"] = list(base.offset)
            values["rotation_columns"] = [list(c) for c in base.rotation_columns]
        write_table(config_path, ("cameras", args.profile), values,
                    comment=f"calibrated by `helideck calibrate`: {result.rms_px:.3f} px RMS, {result.views_used} views")
        print(f"wrote [cameras.{args.profile}] to {config_path}", file=log)
    if args.json:
        print(json.dumps(summary))
    return 0


def _summary(result: CalibrationResult, profile: str, seen: int, found: int, missing: list[str]) -> dict:
    return {
        "profile": profile, "pictures": seen, "boards_found": found,
        "views_used": result.views_used, "views_rejected": result.views_rejected,
        "width": result.width, "height": result.height,
        "fx": result.fx, "fy": result.fy, "cx": result.cx, "cy": result.cy,
        "distortion": list(result.distortion), "rms_px": result.rms_px,
        "std_px": dict(zip(("fx", "fy", "cx", "cy"), result.std_px)),
        "coverage": [list(r) for r in result.coverage], "coverage_missing": missing,
    }
