"""``helideck tune IMAGES... | --drone HOST``: colour thresholds for today's light.

Without ``--click`` it prints, for every configured colour profile, in how
many of the pictures the pad is found: which profile suits the light. With
``--click X,Y`` (a pixel on the green disc of the first picture, or of
``--click-image N``) it suggests a new profile from that picture, prints it
and its availability beside the others', and ``--save NAME`` writes it to
``[vision.hsv_profiles.NAME]`` (select it with ``[vision] profile`` or in
the console's Tuning panel).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import re
import sys
from pathlib import Path

import cv2
import numpy as np

from daemon.errors import CommandError
from daemon.field.config_edit import write_table
from daemon.field.sources import Picture, drone_pictures, image_files
from daemon.settings import Settings, default_config_path, load_settings
from estimation.hsv import HsvProfile
from estimation.tuning import Availability, TuningError, availability, masks, profile_table, suggest_profile

PROFILE_NAME = re.compile(r"^[A-Za-z0-9_-]{1,40}$")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("tune", help="compare colour profiles on pictures; suggest and save one from a click on the pad")
    parser.add_argument("images", nargs="*", metavar="IMAGE", help="pictures of the pad in today's light")
    parser.add_argument("--drone", metavar="HOST", help="take the pictures from the drone's live bottom camera instead")
    parser.add_argument("--seconds", type=float, default=5.0, help="--drone: how long to collect pictures (default 5)")
    parser.add_argument("--click", metavar="X,Y", help="a pixel on the green disc (columns, rows) to suggest a profile from")
    parser.add_argument("--click-image", type=int, default=0, metavar="N", help="which picture the click is on (0-based, default 0)")
    parser.add_argument("--base", metavar="PROFILE", help="profile whose boxes fill in a colour too small to sample (default: [vision] profile)")
    parser.add_argument("--save", metavar="NAME", help="save the suggestion as [vision.hsv_profiles.NAME]")
    parser.add_argument("--pipeline", choices=("default", "thesis"), help="pipeline to count detections with (default: [vision] pipeline)")
    parser.add_argument("--camera", help="camera profile (default: [vision] camera)")
    parser.add_argument("--compare", metavar="NAMES", help="comma-separated profiles to count detections for (default: all configured)")
    parser.add_argument("--masks", metavar="DIR", help="write the green/orange/white masks of the click picture as PNGs here")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(func=run)


def parse_click(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*,\s*(\d+)\s*", text)
    if not match:
        raise CommandError(f"--click {text!r}: write the pixel as X,Y (column, row), e.g. --click 320,200")
    return int(match.group(1)), int(match.group(2))


def _pictures(args: argparse.Namespace) -> list[Picture]:
    if args.drone:
        if args.images:
            raise CommandError("give either IMAGE files or --drone HOST, not both")

        async def collect() -> list[Picture]:
            # About ten pictures spread over the interval: enough variety, little memory.
            interval = max(0.05, args.seconds / 10.0)
            return [p async for p in drone_pictures(args.drone, args.config, args.seconds, min_interval_s=interval)]

        return asyncio.run(collect())
    if not args.images:
        raise CommandError("give pictures of the pad (IMAGE files) or --drone HOST")
    return list(image_files(args.images))


def make_pipeline_factory(settings: Settings, pipeline: str, camera_name: str, profile: HsvProfile):
    from estimation.pipeline import DefaultPipeline, ThesisPipeline

    camera = settings.camera(camera_name)
    vision = settings.vision
    if pipeline == "thesis":
        return lambda: ThesisPipeline(settings.pad, camera, profile, vision.thesis)
    return lambda: DefaultPipeline(settings.pad, camera, profile, vision.default)


def run(args: argparse.Namespace) -> int:
    if not 0.0 < args.seconds <= 600.0:
        raise CommandError(f"--seconds {args.seconds:g}: give a duration between 0 and 600 s")
    config_path = Path(args.config) if args.config else default_config_path()  # saved into; created if missing
    settings = load_settings(args.config)
    vision = settings.vision
    pipeline = args.pipeline or vision.pipeline
    camera_name = args.camera or vision.camera
    settings.camera(camera_name)  # a wrong name fails now, naming the profiles there are
    if args.save and not PROFILE_NAME.match(args.save):
        raise CommandError(f"--save {args.save!r}: a profile name is 1-40 letters, digits, '-' or '_'")
    if args.save and not args.click:
        raise CommandError("--save needs --click X,Y on the green disc to suggest the profile from")
    base_name = args.base or vision.profile
    if base_name not in vision.hsv_profiles:
        raise CommandError(f"--base {base_name!r}: no such profile; configured: {', '.join(sorted(vision.hsv_profiles))}")
    compare = list(vision.hsv_profiles) if not args.compare else [n.strip() for n in args.compare.split(",") if n.strip()]
    unknown = [n for n in compare if n not in vision.hsv_profiles]
    if unknown or not compare:
        raise CommandError(f"--compare {args.compare!r}: unknown profile(s) {', '.join(unknown) or '(none given)'}; "
                           f"configured: {', '.join(sorted(vision.hsv_profiles))}")
    if base_name not in compare:
        compare.append(base_name)  # "before" is always the profile in use
    click = parse_click(args.click) if args.click else None
    pictures = _pictures(args)
    if not pictures:
        raise CommandError("no pictures received")
    images = [p.image for p in pictures]
    log = sys.stderr
    if click is not None and not 0 <= args.click_image < len(pictures):
        raise CommandError(f"--click-image {args.click_image}: there are {len(pictures)} picture(s) (0-{len(pictures) - 1})")

    suggestion = picture = None
    if click is not None:  # before the (slow) counting, so a bad click fails at once
        picture = pictures[args.click_image]
        try:
            suggestion = suggest_profile(picture.image, click, settings.pad, settings.tuning, vision.hsv_profiles[base_name])
        except TuningError as error:
            raise CommandError(f"{picture.label}: {error}") from None

    results: list[Availability] = []
    for name in compare:
        profile = vision.hsv_profiles[name]
        result = availability(name, images, make_pipeline_factory(settings, pipeline, camera_name, profile))
        results.append(result)
        print(f"{pipeline} pipeline, profile {result}", file=log)
    report: dict = {"pipeline": pipeline, "pictures": len(images),
                    "availability": {r.profile: {"detected": r.detected, "total": r.total} for r in results}}
    shown_profile = vision.hsv_profiles[base_name]
    if suggestion is not None and picture is not None:
        name = args.save or "suggested"
        tuned = availability(name, images, make_pipeline_factory(settings, pipeline, camera_name, suggestion.profile))
        before = next(r for r in results if r.profile == base_name)
        best = max(results, key=lambda r: r.detected)
        print(f"suggested from a click at {click} on {picture.label} (pixels sampled: "
              + ", ".join(f"{k} {v}" for k, v in suggestion.samples.items()) + ")", file=log)
        for colour, box in profile_table(suggestion.profile).items():
            print(f"  {colour:6s} h {box['h']}  s {box['s']}  v {box['v']}", file=log)
        print(f"availability before: {before} (in use); after: {tuned}"
              + (f"; best configured: {best}" if best.profile != before.profile else ""), file=log)
        report["suggested"] = {"name": name, "profile": profile_table(suggestion.profile), "samples": suggestion.samples,
                               "detected": tuned.detected, "total": tuned.total,
                               "before": {"profile": before.profile, "detected": before.detected, "total": before.total}}
        shown_profile = suggestion.profile
        if args.save:
            write_table(config_path, ("vision", "hsv_profiles", args.save), profile_table(suggestion.profile),
                        comment=f"tuned by `helideck tune` on {picture.label}")
            print(f"saved [vision.hsv_profiles.{args.save}] to {config_path}; use it with [vision] profile = "
                  f"\"{args.save}\" or pick it in the console's Tuning panel", file=log)
            report["saved"] = args.save
    if args.masks:
        _write_masks(Path(args.masks), pictures[args.click_image if click else 0], shown_profile)
    if args.json:
        print(json.dumps(report))
    return 0


def _write_masks(folder: Path, picture: Picture, profile: HsvProfile) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for colour, mask in masks(picture.image, profile).items():
            cv2.imwrite(str(folder / f"{colour}.png"), mask)
        overlay = picture.image.copy()
        tint = {"green": (0, 255, 0), "orange": (0, 140, 255), "white": (255, 255, 255)}
        for colour, mask in masks(picture.image, profile).items():
            overlay[mask > 0] = (0.5 * overlay[mask > 0] + 0.5 * np.array(tint[colour])).astype(np.uint8)
        cv2.imwrite(str(folder / "overlay.png"), overlay)
    except OSError as error:
        raise CommandError(f"--masks {folder}: {error.strerror or error}") from None
    print(f"wrote masks of {picture.label} to {folder}", file=sys.stderr)
