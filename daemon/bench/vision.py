"""Vision: both pipelines per frame on the same rendered frames (0.3–10 m), one core."""

from __future__ import annotations

import argparse
import math
import time

import cv2
import numpy as np

from daemon.settings import load_settings
from estimation.frames import body_to_pad
from estimation.pipeline import build_pipeline

HEIGHTS_M: tuple[float, ...] = (0.3, 0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=24, help="rendered frames (spread over the heights)")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs of the default pipeline per frame")
    parser.add_argument("--thesis-frames", type=int, default=None, help="frames the thesis pipeline is timed on (default: all; it costs ~0.3 s each)")
    parser.add_argument("--seed", type=int, default=1)


def rendered_frames(settings, count: int, seed: int) -> list[tuple[np.ndarray, tuple[float, float]]]:  # noqa: ANN001
    """``count`` frames at heights 0.3–10 m with small random offsets, tilts and yaws, and the attitude."""
    from drivers.simulator.render import Scene

    scene = Scene.build(settings.pad)
    camera = settings.camera(settings.vision.camera)
    rng = np.random.default_rng(seed)
    frames = []
    for k in range(count):
        z = HEIGHTS_M[k % len(HEIGHTS_M)]
        roll, pitch = rng.normal(0.0, math.radians(3.0), 2)
        yaw = rng.uniform(-math.pi, math.pi)
        # Keep the pad in view: the camera sits forward of the body centre.
        offset = camera.offset_vector[:2]
        xy = -offset + rng.normal(0.0, 0.05 * z, 2) if z < 1 else rng.normal(0.0, 0.1 * z, 2)
        image = scene.render(camera, np.array([xy[0], xy[1], z]), body_to_pad(roll, pitch, yaw), rng=rng)
        frames.append((image, (float(roll), float(pitch))))
    return frames


def _time(pipeline, image: np.ndarray, attitude, repeat: int, cpu: list[float]) -> list[float]:  # noqa: ANN001
    """Wall-clock ms per run; the thread's CPU ms go to ``cpu`` (robust when other work shares the cores)."""
    out = []
    for _ in range(repeat):
        pipeline.reset()  # every run a single frame: no tracking help from the previous run of the same image
        start, start_cpu = time.perf_counter(), time.thread_time()
        pipeline.process(image, attitude, 0.0)
        out.append((time.perf_counter() - start) * 1000.0)
        cpu.append((time.thread_time() - start_cpu) * 1000.0)
    return out


def run(args: argparse.Namespace) -> dict:
    settings = load_settings(getattr(args, "config", None))
    cv2.setNumThreads(1)  # one core, as the target says; the thesis pipeline gets the same
    frames = rendered_frames(settings, args.frames, args.seed)
    camera = settings.camera(settings.vision.camera)
    default = build_pipeline("default", settings.vision, settings.pad, camera)
    thesis = build_pipeline("thesis", settings.vision, settings.pad, camera)
    for image, attitude in frames[: len(HEIGHTS_M)]:
        default.process(image, attitude, 0.0)  # warm the caches (templates), as a running daemon would be
    times = {"default": [], "thesis": []}
    cpu = {"default": [], "thesis": []}
    thesis_count = len(frames) if args.thesis_frames is None else max(1, min(len(frames), args.thesis_frames))
    detected = {"default": 0, "thesis": 0}
    for k, (image, attitude) in enumerate(frames):
        times["default"] += _time(default, image, attitude, args.repeat, cpu["default"])
        default.reset()
        detected["default"] += default.process(image, attitude, 0.0).estimate is not None
        if k < thesis_count:
            start, start_cpu = time.perf_counter(), time.thread_time()
            result = thesis.process(image, attitude, 0.0)
            times["thesis"].append((time.perf_counter() - start) * 1000.0)
            cpu["thesis"].append((time.thread_time() - start_cpu) * 1000.0)
            detected["thesis"] += result.estimate is not None
    summary = {
        name: {"median": float(np.median(v)), "p99": float(np.percentile(v, 99)), "runs": len(v)} for name, v in times.items()
    }
    return {
        "frames": len(frames),
        "thesis_frames": thesis_count,
        "heights_m": list(HEIGHTS_M),
        "threads": 1,
        "ms_per_frame": summary,
        "speedup": summary["thesis"]["median"] / summary["default"]["median"],
        "cpu_ms_per_frame": {name: {"median": float(np.median(v)), "p99": float(np.percentile(v, 99))} for name, v in cpu.items()},
        "cpu_speedup": float(np.median(cpu["thesis"]) / np.median(cpu["default"])),
        "detected": detected,
    }
