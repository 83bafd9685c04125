"""Flight core: cost of navdata, vision and control ticks; the estimate rates they allow.

A synthetic flight (a drone circling over a heaving deck, noisy navdata,
vision fixes ~100 ms late) is fed through :class:`daemon.core.FlightCore`
in one run; each call is timed with ``perf_counter``. The rates printed are
what one core could sustain if it did nothing else: the daemon needs ≥ 20 Hz
of estimates and a 30 Hz control tick.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import asdict

import numpy as np

from daemon.core import FlightCore
from daemon.settings import load_settings
from drivers.ardrone2.navdata import CtrlState, DroneState, FluState, Navdata
from estimation.vision_types import Features, PoseEstimate, VisionResult


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated flight length")
    parser.add_argument("--navdata-hz", type=float, default=200.0, help="navdata rate (full mode 200, demo 15)")
    parser.add_argument("--vision-hz", type=float, default=30.0)


def _truth(t: float) -> tuple[np.ndarray, np.ndarray, float]:
    w = 2 * math.pi / 8.0
    p = np.array([math.cos(w * t), math.sin(w * t), 2.0 - 0.15 * math.sin(2 * math.pi * t / 7.0)])
    v = np.array([-w * math.sin(w * t), w * math.cos(w * t), 0.0])
    return p, v, math.remainder(0.2 * t, 2 * math.pi)


def _stats(samples: list[float]) -> dict:
    a = np.array(samples) * 1e6
    return {"calls": len(samples), "median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99))}


def run(args: argparse.Namespace) -> dict:
    settings = load_settings(getattr(args, "config", None))
    core = FlightCore(settings)
    rng = np.random.default_rng(0)
    nav_dt, vis_dt, tick_dt = 1.0 / args.navdata_hz, 1.0 / args.vision_hz, 1.0 / settings.control.rate_hz
    nav_cost: list[float] = []
    vision_cost: list[float] = []
    tick_cost: list[float] = []
    estimate_cost: list[float] = []
    next_nav = next_vis = next_tick = 0.0
    step = min(nav_dt, vis_dt, tick_dt) / 2
    t = 0.0
    started = False
    while t < args.seconds:
        p, v, yaw = _truth(t)
        if t >= next_nav:
            next_nav += nav_dt
            c, s = math.cos(yaw), math.sin(yaw)
            body = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]) + rng.normal(0, 0.03, 3)
            flu = FluState(0.0, 0.0, math.remainder(yaw + 1.0, 2 * math.pi), *body, float(p[2] - 0.05))
            nav = Navdata(0x55667788, DroneState(1), 0, 0, {}, 0, flu=flu, ctrl_state=CtrlState.FLYING, battery_percent=80)
            t0 = time.perf_counter()
            core.on_navdata(nav, t)
            nav_cost.append(time.perf_counter() - t0)
        if t >= next_vis:
            next_vis += vis_dt
            cp, _, cyaw = _truth(t - 0.1)
            est = PoseEstimate(t, *(cp + rng.normal(0, 0.005, 3)), cyaw, np.diag([0.005**2] * 3 + [0.01**2]), ("fused",))
            t0 = time.perf_counter()
            core.on_vision(VisionResult(est, {}, Features(), "default", "fused"), t + 0.02)
            vision_cost.append(time.perf_counter() - t0)
        if t >= next_tick:
            next_tick += tick_dt
            if not started and t > 1.0:
                core.set_setpoint((0.0, 0.0, 2.0), 0.0, t)
                started = True
            t0 = time.perf_counter()
            core.tick(t)
            tick_cost.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            core.snapshot(t)
            estimate_cost.append(time.perf_counter() - t0)
        t += step
    def load(reduce) -> float:  # noqa: ANN001 - np.mean or np.median
        return float(100.0 * (reduce(nav_cost) * args.navdata_hz + reduce(vision_cost) * args.vision_hz + reduce(tick_cost) * settings.control.rate_hz))

    return {
        "navdata_hz": args.navdata_hz,
        "vision_hz": args.vision_hz,
        "control_hz": settings.control.rate_hz,
        "on_navdata": _stats(nav_cost),
        "on_vision": _stats(vision_cost),
        "tick": _stats(tick_cost),
        "snapshot": _stats(estimate_cost),
        "core_load_percent": {"mean": load(np.mean), "median": load(np.median)},
        "max_estimate_hz": float(1.0 / max(np.median(estimate_cost), 1e-9)),
        "ekf_stats": asdict(core.ekf.stats),
    }
