"""Rotate: thesis §5.1.6 / Fig. 5.10 — the yaw estimate while the drone turns 360° counter-clockwise at 1 m."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from daemon.eval.manoeuvre import add_common_arguments, compact_series, fly, markdown_summary, plot, summary


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser, duration=24.0)
    parser.add_argument("--height", type=float, default=1.0)
    parser.add_argument("--turn-deg", type=float, default=360.0, help="total counter-clockwise turn over the recording")


def run(args: argparse.Namespace) -> dict:
    turn = math.radians(args.turn_deg)

    def schedule(t: float):
        return ((0.0, 0.0, args.height), math.remainder(turn * min(1.0, t / (0.9 * args.duration)), 2 * math.pi))

    samples, names = fly(args, schedule)
    turned = float(np.degrees(np.sum(np.abs(np.diff(np.unwrap([s.truth[3] for s in samples]))))))
    result = {
        "experiment": "rotate 360° (thesis §5.1.6, Fig. 5.10)",
        "height_m": args.height,
        "turned_deg": turned,
        "summary": summary(samples, names),
        "yaw_deg": compact_series(samples, names, 3),
    }
    if getattr(args, "plots", None):
        plot(Path(args.plots), "rotate", samples, names, (3,), f"yaw while turning {args.turn_deg:g}° at {args.height:g} m")
        result["plots"] = str(args.plots)
    return result


def markdown(result: dict) -> str:
    return markdown_summary(f"Rotate at {result['height_m']:g} m (turned {result['turned_deg']:.0f}°)", result, ("yaw", "x", "y"))
