"""Envelope: seeded landings over every cell of the operating envelope (start × sea × wind × ship × light), at scale.

Each cell of ``envelope.toml`` runs ``--runs-per-cell`` landings; run ``i``
uses seed ``--seed + i``, from which it draws its parameters inside the
cell's ranges (:mod:`daemon.eval.envelope_spec`) and flies the same
lock-step run as ``eval landing`` (:func:`daemon.eval.landing.run_once`).
Runs spread over local processes (``--jobs``) or a Dask cluster
(``--scheduler``); each is deterministic, so where it ran never changes its
result, and ``--cells NAME --seed S`` replays one run exactly.

Per cell: on the pad, touchdown error median / p95 / max, time to land,
go-arounds, runs that left the ship (ended in the sea, off the deck, or more
than ``LEFT_SHIP_MARGIN_M`` farther from the pad than they started), runs
that strayed (went that much farther at some moment, wherever they ended), and
the failures with their seeds and last transitions. Cells the drone cannot
fly (:func:`~daemon.eval.envelope_spec.physical_limits`) are listed with
the reason and run only when asked for (``--outside`` or by exact name),
and are reported apart from the envelope's summary.
"""

from __future__ import annotations

import argparse
import fnmatch
import statistics
import sys
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from daemon.errors import CommandError
from daemon.eval.envelope_spec import AXES, ENVELOPE, Capability, Cell, Envelope, draw_run, load_envelope, physical_limits
from daemon.eval.landing import RunResult, run_once
from daemon.eval.study import run_jobs
from daemon.settings import Settings, load_settings

LEFT_SHIP_MARGIN_M = 3.0  # issue 10: a run that ends more than this farther from the pad than it started has left the ship
LAST_TRANSITIONS = 8  # transitions kept with each run: enough to see how a failure came about
RUNS_PER_CELL = 20


@dataclass(frozen=True)
class EnvelopeJob:
    """One run of one cell: everything a worker needs, picklable."""

    settings: Settings
    envelope: Envelope
    cell: str
    seed: int
    max_time_s: float


def run_job(job: EnvelopeJob) -> dict:
    """Draw run ``job.seed`` of the cell, fly it, score it (module level: local processes and Dask workers call it)."""
    cell = job.envelope.cell(job.cell)
    draw = draw_run(job.envelope, cell, job.seed, job.settings)
    try:
        result = run_once(job.settings, draw.scenario, job.seed, max_time_s=job.max_time_s, start_after_s=job.envelope.run.start_after_s)
    except Exception as error:  # a bug in one run is that run's failure, reported with where it was; the study goes on
        return crashed(cell.name, job.seed, draw.parameters, error)
    return score(result, cell.name, draw.parameters, job.settings)


def crashed(cell: str, seed: int, parameters: dict[str, float], error: Exception) -> dict:
    """The report line of a run whose code raised: a failure like any other, naming the error and its place."""
    frame = traceback.extract_tb(error.__traceback__)[-1] if error.__traceback__ else None
    where = f" at {Path(frame.filename).name}:{frame.lineno} in {frame.name}" if frame else ""
    return {
        "cell": cell, "seed": seed, "on_pad": False, "landed": False, "crashed": True,
        "outcome": f"crashed: {type(error).__name__}: {error}{where}",
        "surface": None, "touchdown_error_m": None, "time_s": None, "go_arounds": 0, "left_ship": None, "strayed": False,
        "never_landed": False, "battery_forced": False, "final_phase": None, "parameters": parameters, "last_transitions": [],
    }


def score(result: RunResult, cell: str, parameters: dict[str, float], settings: Settings) -> dict:
    """One run's line of the report: outcome, errors, and why it failed if it did."""
    go_arounds = sum(1 for tr in result.transitions if tr["kind"] == "planner" and tr["to"] == "GO_AROUND")
    left_ship = None
    if result.surface == "sea":
        left_ship = "ended in the sea"
    elif result.end_surface == "sea":
        left_ship = "ended off the deck, over the sea"
    elif result.end_offset_m > result.start_offset_m + LEFT_SHIP_MARGIN_M:
        left_ship = f"ended {result.end_offset_m:.1f} m from the pad, having started {result.start_offset_m:.1f} m from it"
    # Stray: out beyond the margin at some moment, whether or not it came back (a swing in a gust, a wide search).
    strayed = result.max_offset_m > result.start_offset_m + LEFT_SHIP_MARGIN_M
    battery = any("battery" in tr["reason"] for tr in result.transitions)
    if result.on_pad:
        outcome = "on the pad"
    elif not result.landed:
        outcome = f"never landed (still flying, in {result.final_phase}, when the run's time was up)"
    else:
        outcome = f"touched down on the {result.surface} {result.touchdown_error_m:.2f} m from the pad centre"
    return {
        "cell": cell,
        "seed": result.seed,
        "on_pad": result.on_pad,
        "landed": result.landed,
        "outcome": outcome,
        "surface": result.surface,
        "touchdown_error_m": result.touchdown_error_m,
        "time_s": result.time_s,
        "go_arounds": go_arounds,
        "left_ship": left_ship,
        "strayed": strayed,
        "never_landed": not result.landed,
        "battery_forced": battery,
        "final_phase": result.final_phase,
        "max_offset_m": round(result.max_offset_m, 4),
        "start_offset_m": round(result.start_offset_m, 4),
        "end_offset_m": round(result.end_offset_m, 4),
        "estimate_error_m": result.estimate_error_m,
        "battery_percent": round(result.battery_percent, 2),
        "vision_frames": result.vision_frames,
        "vision_fixes": result.vision_fixes,
        "crashed": False,
        "parameters": parameters,
        "last_transitions": result.transitions[-LAST_TRANSITIONS:],
        "wall_s": round(result.wall_s, 2),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--envelope", metavar="FILE", default=str(ENVELOPE), help="envelope TOML (default: the bundled one)")
    parser.add_argument("--runs-per-cell", type=int, default=None, metavar="N", help=f"seeded runs per cell (default {RUNS_PER_CELL}; 1 when --seed is given alone)")
    parser.add_argument("--cells", default="*", metavar="PATTERN", help="comma-separated cell names or shell patterns (default: every cell)")
    parser.add_argument("--seed", type=int, default=None, help="first seed: run i of a cell uses seed + i (default 1); --cells NAME --seed S replays that run")
    parser.add_argument("--outside", action="store_true", help="also run the cells outside the envelope (reported apart)")
    parser.add_argument("--max-time", type=float, default=None, metavar="S", help="simulated seconds before a run counts as never landed (default: the envelope's [run] max_time_s)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N", help="local processes (each run is deterministic either way; unused with --scheduler)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None, help="run on a Dask cluster, e.g. tcp://HOST:8786 (needs the [cluster] extra)")


def _select(envelope: Envelope, pattern: str) -> list[Cell]:
    patterns = [p.strip() for p in pattern.split(",") if p.strip()]
    if not patterns:
        raise CommandError("--cells needs at least one name or pattern")
    chosen = [c for c in envelope.cells if any(fnmatch.fnmatchcase(c.name, p) for p in patterns)]
    unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(c.name, p) for c in envelope.cells)]
    if unmatched:
        raise CommandError(f"--cells: {unmatched[0]!r} matches no cell (cells: {', '.join(c.name for c in envelope.cells)})")
    return chosen


def run(args: argparse.Namespace) -> dict:
    runs_per_cell = args.runs_per_cell if args.runs_per_cell is not None else (1 if args.seed is not None else RUNS_PER_CELL)
    first_seed = 1 if args.seed is None else args.seed
    if runs_per_cell < 1:
        raise CommandError("--runs-per-cell must be at least 1")
    if args.jobs < 1:
        raise CommandError("--jobs must be at least 1")
    if args.max_time is not None and args.max_time <= 0:
        raise CommandError("--max-time must be positive")
    settings = load_settings(args.config)
    envelope = load_envelope(args.envelope)
    cells = _select(envelope, args.cells)
    exact = {p.strip() for p in args.cells.split(",")}
    limits = {c.name: physical_limits(envelope, c, settings) for c in envelope.cells}
    to_run = [c for c in cells if not limits[c.name] or args.outside or c.name in exact]
    max_time = args.max_time if args.max_time is not None else envelope.run.max_time_s
    jobs = [EnvelopeJob(settings, envelope, c.name, first_seed + i, max_time) for c in to_run for i in range(runs_per_cell)]
    where = f"the Dask cluster at {args.scheduler}" if args.scheduler else f"{args.jobs} local process{'es' if args.jobs > 1 else ''}"
    print(f"eval envelope: {len(to_run)} cells × {runs_per_cell} runs = {len(jobs)} runs on {where}", file=sys.stderr, flush=True)
    progress = _Progress(to_run, runs_per_cell)
    runs = run_jobs(run_job, jobs, workers=args.jobs, scheduler=args.scheduler, on_done=progress.done)
    by_cell: dict[str, list[dict]] = {c.name: [] for c in cells}
    for r in runs:
        by_cell[r["cell"]].append(r)
    report = [_cell_report(c, by_cell[c.name], limits[c.name]) for c in cells]
    result = {
        "evaluation": "envelope",
        "envelope": envelope.name,
        "runs_per_cell": runs_per_cell,
        "first_seed": first_seed,
        "max_time_s": max_time,
        "capability": _capability(settings),
        "cells": report,
        "summary": summarise(report),
        "outside_summary": summarise(report, outside=True),
    }
    if getattr(args, "plots", None):
        path = write_heat_map(Path(args.plots), result)
        result["plots"] = [str(path)]
    return result


class _Progress:
    """A line on stderr as each cell completes (runs finish in any order when spread out)."""

    def __init__(self, cells: list[Cell], runs_per_cell: int) -> None:
        self.left = {c.name: runs_per_cell for c in cells}
        self.on_pad = {c.name: 0 for c in cells}
        self.total, self.finished, self.started = len(cells) * runs_per_cell, 0, time.monotonic()

    def done(self, index: int, run: dict) -> None:
        name = run["cell"]
        self.left[name] -= 1
        self.on_pad[name] += run["on_pad"]
        self.finished += 1
        if self.left[name] == 0:
            runs = self.finished
            elapsed = time.monotonic() - self.started
            print(f"  {name}: {self.on_pad[name]} on the pad ({runs}/{self.total} runs done, {elapsed:.0f} s)", file=sys.stderr, flush=True)


def _capability(settings: Settings) -> dict:
    can = Capability.of(settings)
    return {"tilt_deg": round(float(np.degrees(can.tilt)), 2), "top_airspeed_m_s": round(can.top_airspeed, 2), "climb_rate_m_s": round(can.climb_rate, 2), "yaw_rate_deg_s": round(float(np.degrees(can.yaw_rate)), 1)}


def _cell_report(cell: Cell, runs: list[dict], reasons: list[str]) -> dict:
    errors = sorted(r["touchdown_error_m"] for r in runs if r["touchdown_error_m"] is not None)
    times = [r["time_s"] for r in runs if r["landed"]]
    on_pad = sum(r["on_pad"] for r in runs)
    failures = [
        {k: r[k] for k in ("seed", "outcome", "touchdown_error_m", "surface", "final_phase", "left_ship", "go_arounds", "parameters", "strayed", "last_transitions")}
        | {"replay": f"helideck eval envelope --cells {cell.name} --seed {r['seed']}"}
        for r in runs
        if not r["on_pad"] or r["left_ship"] or r["strayed"]
    ]
    return {
        "name": cell.name,
        **{axis: getattr(cell, axis) for axis in AXES},
        "runs": len(runs),
        "on_pad": on_pad,
        "on_pad_percent": 100.0 * on_pad / len(runs) if runs else None,
        "median_error_m": statistics.median(errors) if errors else None,
        "p95_error_m": float(np.percentile(errors, 95)) if errors else None,
        "max_error_m": errors[-1] if errors else None,
        "median_time_s": statistics.median(times) if times else None,
        "go_arounds": sum(r["go_arounds"] for r in runs),
        "left_ship": sum(1 for r in runs if r["left_ship"]),
        "strayed": sum(r["strayed"] for r in runs),
        "never_landed": sum(r["never_landed"] for r in runs),
        "battery_forced": sum(r["battery_forced"] for r in runs),
        "crashed": sum(r["crashed"] for r in runs),
        "outside_envelope": bool(reasons),
        "outside_reasons": reasons,
        "failures": failures,
        "run_results": runs,
    }


def summarise(cells: list[dict], outside: bool = False) -> dict:
    """Over the cells inside the envelope (or, with ``outside``, those outside it) that ran."""
    chosen = [c for c in cells if c["outside_envelope"] == outside and c["runs"]]
    runs = [r for c in chosen for r in c["run_results"]]
    errors = [r["touchdown_error_m"] for r in runs if r["touchdown_error_m"] is not None]
    on_pad = sum(r["on_pad"] for r in runs)
    percents = [c["on_pad_percent"] for c in chosen]
    return {
        "cells": len(chosen),
        "runs": len(runs),
        "on_pad": on_pad,
        "on_pad_percent": 100.0 * on_pad / len(runs) if runs else None,
        "worst_cell_on_pad_percent": min(percents) if percents else None,
        "median_error_m": statistics.median(errors) if errors else None,
        "worst_cell_median_error_m": max((c["median_error_m"] for c in chosen if c["median_error_m"] is not None), default=None),
        "left_ship": sum(1 for r in runs if r["left_ship"]),
        "strayed": sum(r["strayed"] for r in runs),
        "hovered_until_battery_empty": sum(1 for r in runs if r["never_landed"] or r["battery_forced"]),
        "go_arounds": sum(r["go_arounds"] for r in runs),
        "crashed": sum(r["crashed"] for r in runs),
        "targets": {"cell_on_pad_percent": 95.0, "on_pad_percent": 98.0, "median_error_m": 0.05, "cell_median_error_m": 0.10, "left_ship": 0, "hovered_until_battery_empty": 0, "crashed": 0},
    }


# --------------------------------------------------------------------------- report


def _cm(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.1f}"


def markdown(result: dict) -> str:
    lines = [
        f"# Envelope `{result['envelope']}` — {result['runs_per_cell']} runs per cell from seed {result['first_seed']}",
        "",
        f"Drone: {result['capability']['tilt_deg']:g}° tilt → top airspeed {result['capability']['top_airspeed_m_s']:g} m/s, "
        f"climb {result['capability']['climb_rate_m_s']:g} m/s. Runs end after {result['max_time_s']:g} s simulated.",
        "",
        "| cell | start | sea | wind | ship | light | runs | on pad | % | median cm | p95 cm | max cm | time s | go-arounds | left ship | never landed |",
        "|---|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in result["cells"]:
        axes = " | ".join(c[a] for a in AXES)
        name = f"{c['name']} (outside)" if c["outside_envelope"] else c["name"]
        if not c["runs"]:
            lines.append(f"| {name} | {axes} | not run |" + " |" * 9)
            continue
        tim = "—" if c["median_time_s"] is None else f"{c['median_time_s']:.0f}"
        lines.append(
            f"| {name} | {axes} | {c['runs']} | {c['on_pad']} | {c['on_pad_percent']:.0f} | {_cm(c['median_error_m'])} | {_cm(c['p95_error_m'])} | "
            f"{_cm(c['max_error_m'])} | {tim} | {c['go_arounds']} | {c['left_ship']} | {c['never_landed']} |"
        )
    for title, s in (("Inside the envelope", result["summary"]), ("Outside the envelope (reported apart)", result["outside_summary"])):
        if not s["runs"]:
            continue
        lines += [
            "",
            f"**{title}**: {s['cells']} cells, {s['runs']} runs, {s['on_pad']} on the pad ({s['on_pad_percent']:.1f} %, worst cell {s['worst_cell_on_pad_percent']:.0f} %), "
            f"median error {_cm(s['median_error_m'])} cm (worst cell {_cm(s['worst_cell_median_error_m'])} cm), left the ship {s['left_ship']} "
            f"(strayed more than {LEFT_SHIP_MARGIN_M:g} m farther out at some moment {s['strayed']}), hovered until the battery emptied {s['hovered_until_battery_empty']}, go-arounds {s['go_arounds']}.",
        ]
    outside = [c for c in result["cells"] if c["outside_envelope"]]
    if outside:
        lines += ["", "## Outside the envelope", ""]
        lines += [f"- **{c['name']}**: {'; '.join(c['outside_reasons'])}" for c in outside]
    failing = [c for c in result["cells"] if c["failures"]]
    if failing:
        lines += ["", "## Failures", ""]
        for c in failing:
            for f in c["failures"]:
                path = " → ".join(f"{tr['to']} ({tr['reason']})" for tr in f["last_transitions"][-4:])
                extra = f"; left the ship: {f['left_ship']}" if f["left_ship"] else ("; strayed out and came back" if f["strayed"] else "")
                lines.append(f"- `{c['name']}` seed {f['seed']}: {f['outcome']}{extra}. Last: {path}")
    return "\n".join(lines) + "\n"


def write_heat_map(directory: Path, result: dict) -> Path:
    """``envelope-heatmap.png``: on-pad % of every cell (rows) beside its axis values, and per axis value over the cells."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LinearSegmentedColormap

    directory.mkdir(parents=True, exist_ok=True)
    cells = result["cells"]
    # Red below the 95 % a cell must reach, white at it, blue above; cells not run are grey.
    cmap = LinearSegmentedColormap.from_list("onpad", [(0.0, "#b2182b"), (0.8, "#f4a582"), (0.95, "#f7f7f7"), (1.0, "#2166ac")]).with_extremes(bad="#d9d9d9")
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 0.32 * len(cells) + 2.5), gridspec_kw={"width_ratios": [1.1, 1.0]})
    grid = np.full((len(cells), 1), np.nan)
    for i, c in enumerate(cells):
        if c["runs"]:
            grid[i, 0] = c["on_pad_percent"]
    left.imshow(np.ma.masked_invalid(grid), cmap=cmap, vmin=0, vmax=100, aspect="auto")
    for i, c in enumerate(cells):
        text = "not run" if not c["runs"] else f"{c['on_pad_percent']:.0f} % ({c['on_pad']}/{c['runs']})"
        left.text(0, i, text + ("  outside" if c["outside_envelope"] else ""), ha="center", va="center", fontsize=8)
    left.set_yticks(range(len(cells)), [f"{c['name']}  [{', '.join(c[a] for a in AXES)}]" for c in cells], fontsize=7)
    left.set_xticks([])
    left.set_title("on the pad, per cell")
    # Per axis value: over the cells inside the envelope that ran and have that value.
    values = {axis: list(dict.fromkeys(c[axis] for c in cells)) for axis in AXES}
    width = max(len(v) for v in values.values())
    marginal = np.full((len(AXES), width), np.nan)
    labels: dict[tuple[int, int], str] = {}
    for row, axis in enumerate(AXES):
        for col, value in enumerate(values[axis]):
            runs = [r for c in cells if c[axis] == value and not c["outside_envelope"] for r in c["run_results"]]
            if runs:
                marginal[row, col] = 100.0 * sum(r["on_pad"] for r in runs) / len(runs)
            labels[(row, col)] = f"{value}\n" + ("—" if not runs else f"{marginal[row, col]:.0f} % of {len(runs)}")
    image = right.imshow(np.ma.masked_invalid(marginal), cmap=cmap, vmin=0, vmax=100, aspect="auto")
    for (row, col), text in labels.items():
        right.text(col, row, text, ha="center", va="center", fontsize=8)
    right.set_yticks(range(len(AXES)), AXES)
    right.set_xticks([])
    right.set_title("on the pad, per axis value (cells inside the envelope)")
    fig.colorbar(image, ax=right, label="on the pad (%)", fraction=0.05)
    fig.suptitle(f"Envelope {result['envelope']}: {result['runs_per_cell']} runs per cell, seeds from {result['first_seed']}")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = directory / "envelope-heatmap.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
