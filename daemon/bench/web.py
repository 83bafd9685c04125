"""Console figures on the real daemon + simulator: REST latency, telemetry rate, video fps, control-tick delay under stalled clients.

Everything runs as in ``helideck run`` (simulator process, FlightDaemon and
console in one event loop). The control loop's own ticks are timed while
quiet windows alternate with windows in which MJPEG and WebSocket clients
connect and never read; load from other processes hits both kinds alike,
so the best window of each kind is compared (issue 6: < 5 ms added).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

from daemon.bench.web_clients import TickTimes, count_mjpeg_frames, p99, stalled_mjpeg_client, stalled_websocket_client
from daemon.errors import HelideckError
from daemon.settings import Settings, load_settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--windows", type=int, default=3, help="quiet/stalled window pairs (default 3)")
    parser.add_argument("--window-s", type=float, default=2.5, help="seconds per window (default 2.5)")
    parser.add_argument("--requests", type=int, default=200, help="GET /api/state requests timed (default 200)")


def _summary(delays: list[float]) -> dict[str, float]:
    return {"p50_ms": round(statistics.median(delays), 3), "p99_ms": round(p99(delays), 3), "max_ms": round(delays[-1], 3), "mean_ms": round(statistics.fmean(delays), 3)}


async def _telemetry_rate(port: int, seconds: float) -> float:
    import websockets

    async with websockets.connect(f"ws://127.0.0.1:{port}/api/telemetry", open_timeout=5) as ws:
        first = json.loads(await ws.recv())["t"]
        count, last = 0, first
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            async with asyncio.timeout(2):
                last = json.loads(await ws.recv())["t"]
            count += 1
        return count / max(last - first, 1e-6)


async def _rest_latency(port: int, requests: int) -> dict[str, float]:
    import httpx

    async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}", timeout=5) as client:
        await client.get("/api/state")
        times = []
        for _ in range(requests):
            start = time.perf_counter()
            response = await client.get("/api/state")
            times.append((time.perf_counter() - start) * 1e3)
            response.raise_for_status()
    times.sort()
    return {"p50_ms": round(statistics.median(times), 3), "p99_ms": round(p99(times), 3)}


async def measure_console(settings: Settings, *, windows: int = 3, window_s: float = 2.5, requests: int = 200, config_path: str | None = None,
                          on_windows: Callable[[list[tuple[float, float, float]]], None] | None = None) -> dict[str, Any]:
    """The figures below; ``on_windows`` gets each (quiet start, stalled start, stalled end) in perf_counter s."""
    from daemon.runtime import FlightDaemon, LinkTarget
    from daemon.sim_process import SimulatorProcess
    from web.app import create_app
    from web.server import serve

    period = 1.0 / settings.control.rate_hz
    async with SimulatorProcess(config_path) as sim:
        target = LinkTarget("127.0.0.1", sim.ports, simulated=True, truth_port=sim.truth_port)
        async with FlightDaemon(settings, target, record=False, gamepad=False) as daemon:
            ticks = TickTimes(daemon.rates["control"])
            app = create_app(daemon, settings.web, token=None, pad=settings.pad)
            listening = asyncio.get_running_loop().create_future()
            server = asyncio.create_task(serve(app, "127.0.0.1", 0, on_listening=listening.set_result))
            port = await listening
            stalled: list = []
            try:
                for _ in range(10):  # link, decoder and vision worker take a few seconds to come up
                    if await count_mjpeg_frames(port, 2.0) > 10:
                        break
                else:
                    raise HelideckError("bench web: no video from the daemon within 20 s")
                rest = await _rest_latency(port, requests)
                telemetry_hz = await _telemetry_rate(port, 3.0)
                published_hz = daemon.rates["telemetry"].rate(daemon.now())  # the publisher's last 2 s of those 3
                hub = app.state.console.video
                published = hub.published
                viewer = asyncio.create_task(count_mjpeg_frames(port, windows * 2 * window_s))
                started = time.perf_counter()
                quiet, stall, spans = [], [], []
                cpu_quiet = cpu_stall = 0.0  # the event-loop thread's own CPU time
                for _ in range(windows):
                    t0, c0 = time.perf_counter(), time.thread_time()
                    await asyncio.sleep(window_s)
                    t1, c1 = time.perf_counter(), time.thread_time()
                    stalled += [stalled_mjpeg_client(port) for _ in range(3)] + [stalled_websocket_client(port) for _ in range(3)]
                    stalled.append(stalled_websocket_client(port, "/api/external"))
                    await asyncio.sleep(window_s)
                    t2, c2 = time.perf_counter(), time.thread_time()
                    for sock in stalled:
                        sock.close()
                    stalled.clear()
                    quiet.append(ticks.delays_ms(t0, t1, period))
                    stall.append(ticks.delays_ms(t1, t2, period))
                    cpu_quiet += c1 - c0
                    cpu_stall += c2 - c1
                    spans.append((t0, t1, t2))
                frames = await viewer
                elapsed = time.perf_counter() - started
                made = hub.published - published
            finally:
                for sock in stalled:
                    sock.close()
                server.cancel()
                try:
                    await server
                except asyncio.CancelledError:
                    pass
    if on_windows is not None:
        on_windows(spans)
    best_quiet, best_stall = min(quiet, key=p99), min(stall, key=p99)
    return {
        "rest_state_latency": rest,
        "telemetry_hz": round(telemetry_hz, 2),
        "telemetry_published_hz": round(published_hz, 2),
        "video_fps_to_viewer": round(frames / elapsed, 2),
        "video_fps_made_by_daemon": round(made / elapsed, 2),
        "control_hz": settings.control.rate_hz,
        "control_tick_delay_quiet": _summary(best_quiet),
        "control_tick_delay_7_stalled_clients": _summary(best_stall),
        "added_p99_ms": round(p99(best_stall) - p99(best_quiet), 3),
        "ticks_per_stalled_window": min(len(w) for w in stall),
        "ticks_per_quiet_window": min(len(w) for w in quiet),
        "window_p99_ms": {"quiet": [round(p99(w), 2) for w in quiet], "stalled": [round(p99(w), 2) for w in stall]},
        "loop_thread_cpu_percent": {"quiet": round(100 * cpu_quiet / (windows * window_s), 2), "stalled": round(100 * cpu_stall / (windows * window_s), 2)},
    }


def run(args: argparse.Namespace) -> dict:
    settings = load_settings(args.config)
    return asyncio.run(measure_console(settings, windows=args.windows, window_s=args.window_s, requests=args.requests, config_path=args.config))
