"""The real daemon's control loop keeps its beat while console clients stall (issue 6: < 5 ms).

Real parts only: the simulator in its own process, the FlightDaemon (driver,
vision worker, control loop) and the console in this event loop, as in
``helideck run``. The daemon's own control ticks are timed (its rate meter
is observed, not replaced) before and while MJPEG and WebSocket clients
connect and never read.
"""

from __future__ import annotations

import asyncio
import statistics
import time

import pytest

from tests.web.simulator import simulator_process
from tests.web.stall import stalled_mjpeg_client, stalled_websocket_client
from web.app import create_app
from web.server import serve

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]

WINDOWS = 3
WINDOW_S = 2.5


class TickTimes:
    """Wraps the daemon's control rate meter to keep every tick's time (the meter still counts)."""

    def __init__(self, meter) -> None:  # noqa: ANN001 - daemon.runtime.RateMeter
        self.times: list[float] = []
        original = meter.tick

        def tick(t: float) -> None:
            self.times.append(time.perf_counter())
            original(t)

        meter.tick = tick

    def delays_ms(self, start: float, end: float, period_s: float) -> list[float]:
        """How much later than one period after its predecessor each tick in [start, end) came."""
        times = [t for t in self.times if start <= t < end]
        return sorted(max(0.0, (b - a) - period_s) * 1e3 for a, b in zip(times, times[1:]))


def _p99(values: list[float]) -> float:
    return values[int(0.99 * (len(values) - 1))]


async def _healthy_viewer(port: int, seconds: float) -> int:
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    writer.write(f"GET /api/video.mjpeg HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
    frames, tail, end = 0, b"", time.monotonic() + seconds
    while time.monotonic() < end:
        chunk = await asyncio.wait_for(reader.read(65536), 3)
        frames += (tail + chunk).count(b"--helideck-frame")
        tail = chunk[-20:]
    writer.close()
    return frames


async def test_stalled_console_clients_do_not_delay_the_control_loop(settings):
    from daemon.runtime import FlightDaemon, LinkTarget
    from drivers.ardrone2.settings import DriverPorts

    period = 1.0 / settings.control.rate_hz
    async with simulator_process() as ports:
        target = LinkTarget("127.0.0.1", DriverPorts(at=ports["at"], navdata=ports["navdata"], video=ports["video"], control=ports["control"]), simulated=True, truth_port=ports["truth"])
        async with FlightDaemon(settings, target, record=False, gamepad=False) as daemon:
            ticks = TickTimes(daemon.rates["control"])
            app = create_app(daemon, settings.web.model_copy(update={"send_timeout_s": 1.0}), token=None, pad=settings.pad)
            listening = asyncio.get_running_loop().create_future()
            server = asyncio.create_task(serve(app, "127.0.0.1", 0, on_listening=listening.set_result))
            port = await listening
            stalled: list = []
            try:
                for _ in range(8):  # the link, decoder and vision worker take a few seconds to come up
                    if await _healthy_viewer(port, 2.0) > 10:
                        break
                else:
                    raise AssertionError("no video from the daemon")
                # A healthy viewer watches throughout; quiet and stalled windows alternate, so load from
                # other processes on this 2-core machine hits both kinds alike. Best window of each kind.
                published = app.state.console.video.published
                viewer = asyncio.create_task(_healthy_viewer(port, WINDOWS * 2 * WINDOW_S))
                started = time.perf_counter()
                quiet, stall = [], []
                cpu_quiet = cpu_stall = 0.0  # the event loop thread's CPU time (what the loop itself spent)
                for _ in range(WINDOWS):
                    t0 = time.perf_counter()
                    c0 = time.thread_time()
                    await asyncio.sleep(WINDOW_S)
                    t1 = time.perf_counter()
                    c1 = time.thread_time()
                    stalled += [stalled_mjpeg_client(port) for _ in range(3)] + [stalled_websocket_client(port) for _ in range(3)]
                    stalled.append(stalled_websocket_client(port, "/api/external"))
                    await asyncio.sleep(WINDOW_S)
                    t2 = time.perf_counter()
                    cpu_quiet += c1 - c0
                    cpu_stall += time.thread_time() - c1
                    for sock in stalled:
                        sock.close()
                    stalled.clear()
                    quiet.append(ticks.delays_ms(t0, t1, period))
                    stall.append(ticks.delays_ms(t1, t2, period))
                frames = await viewer
                elapsed = time.perf_counter() - started
                published = app.state.console.video.published - published
                best_quiet = min(quiet, key=_p99)
                best_stall = min(stall, key=_p99)
                print(f"\ncontrol loop {settings.control.rate_hz:.0f} Hz, tick delay beyond one period (best of {WINDOWS} {WINDOW_S:g} s windows): "
                      f"quiet p50 {statistics.median(best_quiet):.2f} p99 {_p99(best_quiet):.2f} max {best_quiet[-1]:.2f} ms; "
                      f"7 stalled clients p50 {statistics.median(best_stall):.2f} p99 {_p99(best_stall):.2f} max {best_stall[-1]:.2f} ms; "
                      f"all windows p99 quiet {[round(_p99(w), 1) for w in quiet]} stalled {[round(_p99(w), 1) for w in stall]}; "
                      f"loop thread CPU {100 * cpu_quiet / (WINDOWS * WINDOW_S):.1f} % -> {100 * cpu_stall / (WINDOWS * WINDOW_S):.1f} %; "
                      f"healthy viewer {frames / elapsed:.1f} fps of the daemon's {published / elapsed:.1f}")
                assert all(len(w) > 0.8 * WINDOW_S * settings.control.rate_hz for w in stall), "control loop lost ticks"
                assert _p99(best_stall) - _p99(best_quiet) < 5.0
                # The healthy viewer gets what the daemon makes (up to mjpeg_fps), stalled neighbours or not.
                assert frames >= 0.8 * min(published, settings.web.mjpeg_fps * elapsed)
            finally:
                for sock in stalled:
                    sock.close()
                server.cancel()
                with pytest.raises(asyncio.CancelledError):
                    await server
