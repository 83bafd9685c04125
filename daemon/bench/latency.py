"""Camera-to-command latency: a frame's arrival at the driver → the first PCMD computed with its vision fix.

The daemon flies the built-in simulator (its own process, real sockets, real
H.264) hovering 1.2 m over the pad in SETPOINT mode, so every control tick
computes its PCMD from the fused estimate, while the vision worker runs the
configured pipeline on every frame it can take (loaded, latest frame only).
The control loop stamps each fix on its way: the frame's arrival (last PaVE
byte at the driver), the fix reaching the flight core, the first PCMD computed
after it (:class:`daemon.components.control.FixLatency`). The PCMD goes on the
wire with the driver's next keep-alive, at most ``1 / [driver] keepalive_hz``
later; that part is the driver's and is not counted.

Both ways of scheduling are measured in one run (each with a simulator of
its own, from the same start), because the machine is shared and only
ratios within a run compare: control ticks woken at once by a
new fix (``[daemon] control_on_fix = true``, bounded by ``control_max_hz``) and
ticks only at ``[control] rate_hz``. CPU-time figures (the worker's per frame,
the event loop's share) and the load average say how busy the machine was.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import tempfile
import time
from pathlib import Path

import numpy as np

DURATION_S = 20.0
SETTLE_S = 3.0  # after the set-point: the EKF and the hover settle before samples count
HOVER = 'name = "latency-hover"\ndescription = "Hovering 1.2 m over the pad for the latency bench."\n[start]\nposition = [0.0, 0.0, 1.2]\nflying = true\n'
SIM_NICE = 19  # the simulator stands in for the drone, whose computing is not ours


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=DURATION_S, help="s of samples per scheduling mode")
    parser.add_argument("--modes", default="on_fix,ticks", help="comma-separated subset of on_fix (act on a new fix at once), ticks (only at rate_hz)")


def run(args: argparse.Namespace) -> dict:
    from daemon.settings import load_settings

    config = getattr(args, "config", None)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    return asyncio.run(measure(load_settings(config), config, args.duration, modes))


def spread(values_s: list[float]) -> dict:
    """p50 / p99 / max in ms (and the count)."""
    if not values_s:
        return {"n": 0}
    ms = np.asarray(values_s) * 1000.0
    return {"n": int(ms.size), "p50_ms": round(float(np.median(ms)), 2), "p99_ms": round(float(np.percentile(ms, 99)), 2), "max_ms": round(float(ms.max()), 2)}


async def measure(settings, config_path: str | None, duration_s: float, modes: list[str], sim_nice: int = SIM_NICE) -> dict:  # noqa: ANN001, E501
    """Both scheduling modes, each against a simulator of its own run at ``sim_nice``."""
    from daemon.sim_process import SimulatorProcess

    unknown = set(modes) - {"on_fix", "ticks"}
    if unknown:
        raise ValueError(f"unknown modes {sorted(unknown)}; use on_fix, ticks")
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as scratch:
        scenario = Path(scratch) / "hover.toml"
        scenario.write_text(HOVER)
        results = {}
        for mode in modes:  # a fresh simulator each, so both start from the same hover
            async with SimulatorProcess(config_path, scenario=str(scenario), nice=sim_nice) as sim:
                results[mode] = await _measure_mode(settings, sim, mode == "on_fix", duration_s)
    return {
        "what": "frame arrival at the driver -> first PCMD computed with its fix (the keep-alive sends it within 1/keepalive_hz)",
        "pipeline": f"{settings.vision.pipeline}/{settings.vision.profile}",
        "control_rate_hz": settings.control.rate_hz,
        "control_max_hz": settings.daemon.control_max_hz,
        "cpus": os.cpu_count(),
        "load_average_1_5_15": {"before": [round(x, 2) for x in load_before], "after": [round(x, 2) for x in os.getloadavg()]},
        **results,
    }


async def _measure_mode(settings, sim, on_fix: bool, duration_s: float) -> dict:  # noqa: ANN001
    from daemon.components.link import LinkTarget
    from daemon.errors import HelideckError
    from daemon.interface import SetPoint
    from daemon.runtime import FlightDaemon

    data = settings.model_dump()
    data["daemon"]["control_on_fix"] = on_fix
    chosen = type(settings).model_validate(data)
    target = LinkTarget("127.0.0.1", sim.ports, simulated=True, truth_port=sim.truth_port)
    async with FlightDaemon(chosen, target, record=False, gamepad=False) as daemon:
        await daemon.worker.wait_ready()
        deadline = time.monotonic() + 30.0
        while daemon.core.fused_estimate(daemon.now()) is None:
            if time.monotonic() > deadline:
                raise HelideckError("bench latency: no fused estimate from vision within 30 s")
            await asyncio.sleep(0.1)
        await daemon.set_setpoint(SetPoint(x=0.0, y=0.0, z=1.2))
        await asyncio.sleep(SETTLE_S)
        control, worker = daemon.control, daemon.worker
        control.fix_latencies.clear()
        ticks_before, skipped_before = control.ticks, worker.frames_skipped
        wall0, loop_cpu0, process_cpu0 = time.perf_counter(), time.thread_time(), time.process_time()
        await asyncio.sleep(duration_s)
        wall = time.perf_counter() - wall0
        loop_cpu, process_cpu = time.thread_time() - loop_cpu0, time.process_time() - process_cpu0
        samples = list(control.fix_latencies)
        ticks, skipped = control.ticks - ticks_before, worker.frames_skipped - skipped_before
    return {
        "camera_to_command": spread([s.command_t - s.frame_t for s in samples]),
        "frame_to_fix": spread([s.fix_t - s.frame_t for s in samples]),
        "fix_to_command": spread([s.command_t - s.fix_t for s in samples]),
        "worker_cpu_per_frame": spread([s.vision_cpu_s for s in samples]),
        "control_hz": round(ticks / wall, 2),
        "fixes_per_s": round(len(samples) / wall, 2),
        "frames_skipped_by_worker_per_s": round(skipped / wall, 2),
        "daemon_loop_cpu_percent": round(100.0 * loop_cpu / wall, 1),
        "daemon_process_cpu_percent": round(100.0 * process_cpu / wall, 1),
    }
