"""Hover: thesis §5.1.3 — every method's x, y, z, yaw error while hovering at heights 0.5–10 m (Tables 5.1–5.4)."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import cv2
import numpy as np

from daemon.errors import CommandError
from daemon.eval.vision_flight import VARIABLES, VisionFlight, build_pipelines, calm_scenario, errors, evaluated, pipeline_names, series, statistics
from daemon.settings import load_settings

HEIGHTS_M: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
METHODS: tuple[str, ...] = ("ellipse", "arrow", "corners", "output")
# SPEC §6: the thesis' best method per height, (mean, std) in mm, Tables 5.1 (x) and 5.3 (z).
THESIS_BEST_MM: dict[str, dict[float, tuple[float, float]]] = {
    "x": {0.5: (-2.2, 2.9), 1.0: (-3.4, 5.2), 2.0: (-9.2, 9.5), 3.0: (-13.5, 12.0), 5.0: (-22.4, 21.3), 10.0: (-42.3, 42.7)},
    "z": {0.5: (-6.1, 12.0), 1.0: (-7.7, 4.6), 2.0: (-13.0, 1.3), 3.0: (-7.1, 1.5), 5.0: (22.5, 9.8), 10.0: (40.1, 25.5)},
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--pipeline", default="default,thesis", help="comma-separated pipelines (default: default,thesis)")
    parser.add_argument("--heights", default=",".join(f"{h:g}" for h in HEIGHTS_M), help="comma-separated hover heights, m")
    parser.add_argument("--duration", type=float, default=15.0, help="seconds of hover per height (thesis: 15)")
    parser.add_argument("--rate", type=float, default=20.0, help="sampling rate, Hz (thesis: 20)")
    parser.add_argument("--thesis-every", type=int, default=10, help="run the thesis pipeline on every Nth frame (~0.3 s each)")
    parser.add_argument("--seed", type=int, default=1)


def _heights(text: str) -> list[float]:
    try:
        heights = [float(h) for h in text.split(",") if h.strip()]
    except ValueError:
        raise CommandError(f"--heights expects comma-separated metres, got {text!r}") from None
    if not heights or any(not (0.2 <= h <= 20.0) for h in heights):
        raise CommandError("--heights must name heights between 0.2 and 20 m")
    return heights


def run(args: argparse.Namespace) -> dict:
    settings = load_settings(getattr(args, "config", None))
    names = pipeline_names(args.pipeline)
    heights = _heights(args.heights)
    if not (0 < args.duration <= 600):
        raise CommandError("--duration must be within (0, 600] s")
    if args.thesis_every < 1:
        raise CommandError("--thesis-every must be ≥ 1")
    cv2.setNumThreads(1)
    dt = 1.0 / args.rate
    every = {"thesis": args.thesis_every}
    tables: dict = {}
    timing: dict = {n: [] for n in names}
    plots_data: dict = {}
    for z in heights:
        pipelines = build_pipelines(settings, names)
        timed = {n: _Timed(p, timing[n]) for n, p in pipelines.items()}
        flight = VisionFlight(settings, calm_scenario(), args.seed, timed, every)
        target = (0.0, 0.0, z)
        flight.take_off_to(target)
        samples = []
        for _ in range(max(1, int(round(args.duration * args.rate)))):
            flight.hold(target)
            samples.append(flight.sample(dt))
        flight.close()
        plots_data[z] = samples
        per_height: dict = {}
        for n in names:
            frames = evaluated(samples, n)
            per_height[n] = {"frames": frames}
            for method in METHODS:
                e = errors(samples, n, method)
                per_height[n][method] = {v: statistics(e[v], frames, v == "yaw") for v in VARIABLES}
        tables[f"{z:g}"] = per_height
    result = {
        "experiment": "hover (thesis §5.1.3)",
        "duration_s": args.duration,
        "rate_hz": args.rate,
        "samples_per_height": int(round(args.duration * args.rate)),
        "subsample": {n: (args.thesis_every if n == "thesis" else 1) for n in names},
        "note": "errors in mm (x, y, z) and deg (yaw), estimate minus truth; 'output' is the pipeline's reported pose "
        "(fused for default, first-available for thesis); frames go through H.264; attitude from navdata",
        "ms_per_frame": {n: (float(np.median(v)) if v else None) for n, v in timing.items()},
        "tables": tables,
    }
    if "default" in names:
        result["acceptance"] = acceptance(tables, timing)
    if getattr(args, "plots", None):
        write_plots(Path(args.plots), plots_data, names)
        result["plots"] = str(args.plots)
    return result


class _Timed:
    """Wraps a pipeline to record its wall time per frame (same frames, same run, for the speed ratio)."""

    def __init__(self, pipeline, sink: list[float]) -> None:  # noqa: ANN001
        self.pipeline, self.sink = pipeline, sink

    def process(self, image, attitude, timestamp):  # noqa: ANN001
        start = time.perf_counter()
        out = self.pipeline.process(image, attitude, timestamp)
        self.sink.append((time.perf_counter() - start) * 1000.0)
        return out


def acceptance(tables: dict, timing: dict) -> dict:
    """The issue's acceptance items for the default pipeline's output, per height: value, limit, pass."""
    checks: dict = {}
    for key, per in tables.items():
        z = float(key)
        out = per["default"]["output"]
        items = {}
        for v in ("x", "y", "z"):
            base = THESIS_BEST_MM["x" if v == "y" else v].get(z)
            if base is None:
                continue
            floor = 2.0 if v != "z" else 0.002 * z * 1000.0
            limit_mean, limit_std = max(abs(base[0]) / 2, floor), max(base[1] / 2, floor)
            stat = out[v]
            items[v] = {
                "mean": stat["mean"], "mean_limit": limit_mean, "std": stat["std"], "std_limit": limit_std,
                "availability": stat["availability"],
                "pass": stat["mean"] is not None and abs(stat["mean"]) <= limit_mean and stat["std"] <= limit_std and stat["availability"] >= 0.98,
            }
        yaw = out["yaw"]
        items["yaw"] = {"std": yaw["std"], "std_limit": 1.0, "availability": yaw["availability"],
                        "pass": yaw["std"] is not None and yaw["std"] <= 1.0 and yaw["availability"] >= 0.95}
        checks[key] = items
    speed = None
    if timing.get("default") and timing.get("thesis"):
        ratio = float(np.median(timing["thesis"]) / np.median(timing["default"]))
        speed = {"ratio": ratio, "limit": 50.0, "pass": ratio >= 50.0}
    return {"heights": checks, "speedup": speed, "all_pass": all(i["pass"] for h in checks.values() for i in h.values()) and (speed is None or speed["pass"])}


def _fmt(value: float | None, digits: int = 1) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def markdown(result: dict) -> str:
    """Tables 5.1–5.4 (one per variable): rows height × pipeline × method; min, max, mean, std, availability."""
    lines = [f"# Hover evaluation ({result['duration_s']:g} s at {result['rate_hz']:g} Hz per height)", ""]
    lines.append(f"ms per frame (median): " + ", ".join(f"{n} {_fmt(v, 2)}" for n, v in result["ms_per_frame"].items()))
    lines.append(f"Subsampling: " + ", ".join(f"{n} every {k} frame(s)" for n, k in result["subsample"].items()))
    lines.append("")
    for var, unit in (("x", "mm"), ("y", "mm"), ("z", "mm"), ("yaw", "deg")):
        lines += [f"## {var} error ({unit})", "", "| height (m) | pipeline | method | min | max | mean | std | availability |", "|---|---|---|---|---|---|---|---|"]
        for key, per in result["tables"].items():
            for pipeline, methods in per.items():
                for method in METHODS:
                    s = methods[method][var]
                    avail = "–" if s["availability"] is None else f"{100 * s['availability']:.0f} %"
                    lines.append(f"| {key} | {pipeline} | {method} | {_fmt(s['min'])} | {_fmt(s['max'])} | {_fmt(s['mean'])} | {_fmt(s['std'])} | {avail} |")
        lines.append("")
    acc = result.get("acceptance")
    if acc:
        lines += ["## Acceptance (default, output)", "", "| height (m) | variable | mean | limit | std | limit | availability | pass |", "|---|---|---|---|---|---|---|---|"]
        for key, items in acc["heights"].items():
            for var, i in items.items():
                avail = "–" if i["availability"] is None else f"{100 * i['availability']:.0f} %"
                lines.append(f"| {key} | {var} | {_fmt(i.get('mean'))} | {_fmt(i.get('mean_limit'))} | {_fmt(i['std'])} | {_fmt(i['std_limit'])} | {avail} | {'yes' if i['pass'] else 'NO'} |")
        if acc["speedup"]:
            lines.append(f"\nspeed-up default vs thesis: {acc['speedup']['ratio']:.0f}× (limit 50×): {'yes' if acc['speedup']['pass'] else 'NO'}")
    return "\n".join(lines) + "\n"


def write_plots(directory: Path, data: dict, names: list[str]) -> None:
    """Figs. 5.4–5.7: error over time per method, one panel per height, one file per variable and pipeline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    colours = {"corners": "gold", "arrow": "red", "ellipse": "blue", "output": "black"}  # thesis Fig. 5.1 colours
    for pipeline in names:
        for index, var in enumerate(VARIABLES):
            fig, axes = plt.subplots(len(data), 1, figsize=(8, 2.0 * len(data)), squeeze=False)
            for ax, (z, samples) in zip(axes[:, 0], data.items()):
                truth_t = np.array([s.time_s for s in samples])
                truth_v = np.array([s.truth[index] for s in samples])
                for method in METHODS:
                    t, v = series(samples, pipeline, method, index)
                    if len(t) == 0:
                        continue
                    ref = np.interp(t, truth_t, truth_v)
                    err = np.array([math.remainder(a - b, 2 * math.pi) for a, b in zip(v, ref)]) if var == "yaw" else v - ref
                    err = np.degrees(err) if var == "yaw" else err * 1000.0
                    ax.plot(t - truth_t[0], err, ".", ms=2, color=colours[method], label=method)
                ax.set_ylabel(f"{z:g} m")
                ax.grid(True, alpha=0.3)
            axes[0, 0].set_title(f"{pipeline}: {var} error ({'deg' if var == 'yaw' else 'mm'}) while hovering")
            axes[0, 0].legend(loc="upper right", fontsize=7)
            axes[-1, 0].set_xlabel("time (s)")
            fig.tight_layout()
            fig.savefig(directory / f"hover-{pipeline}-{var}.png", dpi=90)
            plt.close(fig)
