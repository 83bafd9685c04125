"""Study cost: what one lock-step landing run spends, stage by stage, per simulated second and per camera frame.

``eval landing`` and ``eval envelope`` fly :func:`daemon.eval.landing.run_once`
hundreds of times, so its cost decides how long a study takes. This runs
envelope cells (the same seeded draws ``eval envelope`` flies) one after the
other in this process, with a :class:`~daemon.eval.stage_clock.StageClock`
billing every moment of each run to a stage: ``physics`` (flight model, ship,
sensors, wind), ``navdata`` (the simulator's packet and the driver's parser),
``core`` (EKF, planner, control), ``render``, ``encode`` (H.264 + PaVE),
``decode`` (PaVE framer + the driver's H.264 decoder), ``vision`` (the
pipeline), ``commands`` (AT encoder → simulator parser), ``scoring`` (ground
truth read for the score), ``setup`` and ``textures`` (the world's textures,
built once per process and shared by its runs).

CPU time is the process's own and hardly moves with other load; wall time
does (``load_average_1min`` says how busy the machine was). Compare builds by
the CPU figures of runs on the same seeds, or as ratios within one run.
"""

from __future__ import annotations

import argparse
import os

from daemon.eval.envelope_spec import ENVELOPE, draw_run, load_envelope
from daemon.eval.landing import run_once
from daemon.eval.stage_clock import StageClock
from daemon.settings import load_settings

CELLS = "thesis-calm,high-rough-low-sun"
PER_FRAME = ("render", "encode", "decode", "vision")  # the stages that run once per camera frame


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cells", default=CELLS, help=f"comma-separated envelope cells (default {CELLS})")
    parser.add_argument("--seed", type=int, default=1, help="first seed: run i of a cell uses seed + i (default 1)")
    parser.add_argument("--runs", type=int, default=1, help="runs per cell (default 1)")
    parser.add_argument("--max-time", type=float, default=None, metavar="S", help="simulated seconds per run at most (default: the envelope's [run] max_time_s)")
    parser.add_argument("--envelope", metavar="FILE", default=str(ENVELOPE), help="envelope TOML (default: the bundled one)")


def run(args: argparse.Namespace) -> dict:
    from daemon.errors import CommandError

    if args.runs < 1:
        raise CommandError("--runs must be at least 1")
    if args.max_time is not None and args.max_time <= 0:
        raise CommandError("--max-time must be positive")
    settings = load_settings(getattr(args, "config", None))
    envelope = load_envelope(args.envelope)
    names = [name.strip() for name in args.cells.split(",") if name.strip()]
    known = {cell.name for cell in envelope.cells}
    unknown = [name for name in names if name not in known]
    if unknown or not names:
        raise CommandError(f"--cells: {unknown[0] if unknown else args.cells!r} is not a cell (cells: {', '.join(sorted(known))})")
    dt = settings.sim.flight.physics_dt_s
    max_time = args.max_time if args.max_time is not None else envelope.run.max_time_s
    total = StageClock()
    runs = []
    for name in names:
        cell = envelope.cell(name)
        for seed in range(args.seed, args.seed + args.runs):
            draw = draw_run(envelope, cell, seed, settings)
            clock = StageClock()
            result = run_once(settings, draw.scenario, seed, max_time_s=max_time, start_after_s=envelope.run.start_after_s, clock=clock)
            simulated = clock.laps.get("physics", 0) * dt
            runs.append({
                "cell": name,
                "seed": seed,
                "on_pad": result.on_pad,
                "simulated_s": round(simulated, 2),
                "frames": clock.laps.get("render", 0),
                "cpu_s": round(sum(clock.cpu_s.values()), 3),
                "wall_s": round(sum(clock.wall_s.values()), 3),
                "cpu_ms_per_simulated_s": round(1000.0 * sum(clock.cpu_s.values()) / simulated, 1),
            })
            for stage, seconds in clock.cpu_s.items():
                total.cpu_s[stage] = total.cpu_s.get(stage, 0.0) + seconds
                total.wall_s[stage] = total.wall_s.get(stage, 0.0) + clock.wall_s[stage]
                total.laps[stage] = total.laps.get(stage, 0) + clock.laps[stage]
    return summarise(total, runs, dt)


def summarise(total: StageClock, runs: list[dict], dt: float) -> dict:
    simulated = total.laps.get("physics", 0) * dt
    frames = total.laps.get("render", 0)
    cpu, wall = sum(total.cpu_s.values()), sum(total.wall_s.values())
    order = sorted(total.cpu_s, key=total.cpu_s.get, reverse=True)
    stages = {
        stage: {
            "cpu_ms_per_simulated_s": round(1000.0 * total.cpu_s[stage] / simulated, 2),
            "cpu_percent": round(100.0 * total.cpu_s[stage] / cpu, 1),
            "wall_ms_per_simulated_s": round(1000.0 * total.wall_s[stage] / simulated, 2),
        }
        | ({"cpu_ms_per_frame": round(1000.0 * total.cpu_s[stage] / frames, 3)} if stage in PER_FRAME and frames else {})
        for stage in order
    }
    return {
        "runs": runs,
        "simulated_s": round(simulated, 2),
        "frames": frames,
        "cpu_s": round(cpu, 2),
        "wall_s": round(wall, 2),
        "cpu_ms_per_simulated_s": round(1000.0 * cpu / simulated, 1),
        "wall_ms_per_simulated_s": round(1000.0 * wall / simulated, 1),
        "cpu_ms_per_frame": round(1000.0 * cpu / frames, 2) if frames else None,
        "stages": stages,
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
