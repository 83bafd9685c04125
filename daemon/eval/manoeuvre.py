"""Shared loop of the step and rotate evaluations: fly a set-point schedule, record, score, plot."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from daemon.errors import CommandError
from daemon.eval.vision_flight import VARIABLES, Sample, VisionFlight, build_pipelines, calm_scenario, errors, evaluated, pipeline_names, series, statistics
from daemon.settings import load_settings

METHODS: tuple[str, ...] = ("ellipse", "arrow", "corners", "output")
Schedule = Callable[[float], tuple[tuple[float, float, float], float]]  # time → (position, yaw)


def add_common_arguments(parser: argparse.ArgumentParser, duration: float) -> None:
    parser.add_argument("--pipeline", default="default,thesis", help="comma-separated pipelines (default: default,thesis)")
    parser.add_argument("--duration", type=float, default=duration, help="seconds recorded")
    parser.add_argument("--rate", type=float, default=20.0, help="sampling rate, Hz")
    parser.add_argument("--thesis-every", type=int, default=10, help="run the thesis pipeline on every Nth frame")
    parser.add_argument("--seed", type=int, default=1)


def fly(args: argparse.Namespace, schedule: Schedule) -> tuple[list[Sample], list[str]]:
    settings = load_settings(getattr(args, "config", None))
    names = pipeline_names(args.pipeline)
    if not (0 < args.duration <= 600):
        raise CommandError("--duration must be within (0, 600] s")
    if args.thesis_every < 1:
        raise CommandError("--thesis-every must be ≥ 1")
    cv2.setNumThreads(1)
    flight = VisionFlight(settings, calm_scenario(), args.seed, build_pipelines(settings, names), {"thesis": args.thesis_every})
    start, yaw0 = schedule(0.0)
    flight.take_off_to(start, yaw0)
    dt = 1.0 / args.rate
    samples = []
    for k in range(max(1, int(round(args.duration * args.rate)))):
        target, yaw = schedule(k * dt)
        flight.hold(target, yaw)
        samples.append(flight.sample(dt))
    flight.close()
    t0 = samples[0].time_s
    for s in samples:
        s.time_s -= t0
    return samples, names


def summary(samples: list[Sample], names: list[str]) -> dict:
    out: dict = {}
    for n in names:
        frames = evaluated(samples, n)
        out[n] = {"frames": frames}
        for method in METHODS:
            e = errors(samples, n, method)
            out[n][method] = {v: statistics(e[v], frames, v == "yaw") for v in VARIABLES}
    return out


def compact_series(samples: list[Sample], names: list[str], index: int) -> list[dict]:
    """Per-sample truth and every method's value of one variable (m or deg), for the JSON output."""
    rows = []
    scale = math.degrees(1.0) if index == 3 else 1.0
    for s in samples:
        row: dict = {"t": round(s.time_s, 3), "truth": float(s.truth[index] * scale)}
        for n in names:
            r = s.results.get(n)
            if r is None:
                continue
            vals = {}
            for method in METHODS:
                est = r.estimate if method == "output" else r.per_method.get(method)
                value = None if est is None else (est.x, est.y, est.z, est.yaw)[index]
                vals[method] = None if value is None else float(value * scale)
            row[n] = vals
        rows.append(row)
    return rows


def plot(directory: Path, name: str, samples: list[Sample], names: list[str], indices: tuple[int, ...], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    colours = {"corners": "gold", "arrow": "red", "ellipse": "blue", "output": "black"}
    for pipeline in names:
        fig, axes = plt.subplots(len(indices), 1, figsize=(8, 2.6 * len(indices)), squeeze=False)
        for ax, index in zip(axes[:, 0], indices):
            scale = math.degrees(1.0) if index == 3 else 1.0
            ax.plot([s.time_s for s in samples], [s.truth[index] * scale for s in samples], color="grey", lw=3, alpha=0.5, label="truth")
            for method in METHODS:
                t, v = series(samples, pipeline, method, index)
                if len(t):
                    ax.plot(t, v * scale, ".", ms=3, color=colours[method], label=method)
            ax.set_ylabel(f"{VARIABLES[index]} ({'deg' if index == 3 else 'm'})")
            ax.grid(True, alpha=0.3)
        axes[0, 0].set_title(f"{pipeline}: {title}")
        axes[0, 0].legend(loc="best", fontsize=7)
        axes[-1, 0].set_xlabel("time (s)")
        fig.tight_layout()
        fig.savefig(directory / f"{name}-{pipeline}.png", dpi=90)
        plt.close(fig)


def markdown_summary(title: str, result: dict, variables: tuple[str, ...]) -> str:
    lines = [f"# {title}", ""]
    for var in variables:
        unit = "deg" if var == "yaw" else "mm"
        lines += [f"## {var} error ({unit})", "", "| pipeline | method | min | max | mean | std | availability |", "|---|---|---|---|---|---|---|"]
        for pipeline, methods in result["summary"].items():
            for method in METHODS:
                s = methods[method][var]
                f = lambda x: "–" if x is None else f"{x:.1f}"  # noqa: E731
                avail = "–" if s["availability"] is None else f"{100 * s['availability']:.0f} %"
                lines.append(f"| {pipeline} | {method} | {f(s['min'])} | {f(s['max'])} | {f(s['mean'])} | {f(s['std'])} | {avail} |")
        lines.append("")
    return "\n".join(lines)
