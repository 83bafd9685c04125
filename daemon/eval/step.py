"""Step: thesis §5.1.4 / Fig. 5.8 — estimates while the drone climbs from 1 m to 3 m above the pad."""

from __future__ import annotations

import argparse
from pathlib import Path

from daemon.eval.manoeuvre import add_common_arguments, compact_series, fly, markdown_summary, plot, summary


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser, duration=12.0)
    parser.add_argument("--from-height", type=float, default=1.0)
    parser.add_argument("--to-height", type=float, default=3.0)
    parser.add_argument("--step-at", type=float, default=2.0, help="seconds into the recording when the set-point steps")


def run(args: argparse.Namespace) -> dict:
    def schedule(t: float):
        return ((0.0, 0.0, args.from_height if t < args.step_at else args.to_height), 0.0)

    samples, names = fly(args, schedule)
    result = {
        "experiment": "step in z (thesis §5.1.4, Fig. 5.8)",
        "from_height_m": args.from_height,
        "to_height_m": args.to_height,
        "step_at_s": args.step_at,
        "summary": summary(samples, names),
        "z_m": compact_series(samples, names, 2),
        "x_m": compact_series(samples, names, 0),
    }
    if getattr(args, "plots", None):
        plot(Path(args.plots), "step", samples, names, (0, 2), "step from %g m to %g m" % (args.from_height, args.to_height))
        result["plots"] = str(args.plots)
    return result


def markdown(result: dict) -> str:
    return markdown_summary(f"Step {result['from_height_m']:g} m → {result['to_height_m']:g} m", result, ("x", "z"))
