"""``helideck estimate``: run a vision pipeline on image files and print the body pose per image."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import cv2

from daemon.errors import CommandError
from daemon.settings import load_settings
from estimation.pipeline import build_pipeline
from estimation.vision_types import METHOD_NAMES, PoseEstimate, VisionResult


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("estimate", help="estimate the pose from bottom-camera images (one JSON object per image)")
    parser.add_argument("images", nargs="+", metavar="IMAGE", help="image files (PNG, JPEG...)")
    parser.add_argument("--pipeline", choices=("default", "thesis"), default=None, help="default: [vision] pipeline")
    parser.add_argument("--camera", default=None, help="camera profile (default: [vision] camera)")
    parser.add_argument("--profile", default=None, help="HSV colour profile (default: [vision] profile)")
    parser.add_argument("--attitude", default=None, metavar="ROLL_DEG,PITCH_DEG", help="navdata roll and pitch of the drone, degrees (FLU)")
    parser.add_argument("--json", action="store_true", help="one JSON object per line (the only output format)")
    parser.set_defaults(func=run)


def parse_attitude(text: str | None) -> tuple[float, float] | None:
    """``"ROLL_DEG,PITCH_DEG"`` → radians; a clear error for anything else."""
    if text is None:
        return None
    parts = text.split(",")
    if len(parts) != 2:
        raise CommandError(f"--attitude expects ROLL_DEG,PITCH_DEG, got {text!r}")
    try:
        roll_deg, pitch_deg = (float(p) for p in parts)
    except ValueError:
        raise CommandError(f"--attitude expects two numbers in degrees, got {text!r}") from None
    for name, value in (("roll", roll_deg), ("pitch", pitch_deg)):
        if not math.isfinite(value) or abs(value) > 60.0:
            raise CommandError(f"--attitude {name} must be a finite angle within ±60°, got {value:g}")
    return math.radians(roll_deg), math.radians(pitch_deg)


def _method_json(estimate: PoseEstimate | None) -> dict | None:
    return None if estimate is None else estimate.to_json()


def result_json(path: str, result: VisionResult) -> dict:
    """The documented per-image object: body pose in L (m, deg) or nulls, plus every method's own answer."""
    est = result.estimate
    body = est.to_json() if est is not None else None
    out: dict = {
        "image": path,
        "detected": est is not None,
        "method": result.method if est is not None else None,
        "kind": body["kind"] if body else None,
        "x": est.x if est else None,
        "y": est.y if est else None,
        "z": est.z if est else None,
        "yaw_deg": body["yaw_deg"] if body else None,
        "ambiguous": bool(body and body["ambiguous"]),
        "hypotheses": body["hypotheses"] if body else [],
        "relative_position_body": body["relative_position_body"] if body else None,
        "methods": {name: _method_json(result.per_method.get(name)) for name in METHOD_NAMES},
        "pipeline": result.pipeline,
    }
    if body is not None:
        out["std"] = body["std"]
        out["used"] = list(est.methods)
    else:
        out["reason"] = result.note
    return out


def run(args: argparse.Namespace) -> int:
    settings = load_settings(args.config)
    vision = settings.vision
    camera = settings.camera(args.camera or vision.camera)
    profile = args.profile or vision.profile
    if profile not in vision.hsv_profiles:
        raise CommandError(f"unknown colour profile {profile!r}; configured: {', '.join(sorted(vision.hsv_profiles))}")
    attitude = parse_attitude(args.attitude)
    images = []
    for name in args.images:
        if not Path(name).is_file():
            raise CommandError(f"{name}: no such image file")
        image = cv2.imread(name, cv2.IMREAD_COLOR)
        if image is None:
            raise CommandError(f"{name}: not an image OpenCV can read")
        if image.shape[:2] != (camera.height, camera.width):
            raise CommandError(f"{name}: image is {image.shape[1]}×{image.shape[0]} but camera {args.camera or vision.camera!r} is {camera.width}×{camera.height}")
        images.append((name, image))
    # Each image is its own snapshot: a fresh pipeline, so no tracking carries over between files.
    for name, image in images:
        pipeline = build_pipeline(args.pipeline or vision.pipeline, vision, settings.pad, camera, profile)
        print(json.dumps(result_json(name, pipeline.process(image, attitude, 0.0))), flush=True)
    return 0
