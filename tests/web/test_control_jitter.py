"""The real daemon's control loop keeps its beat while console clients stall (issue 6: < 5 ms).

Real parts only, as ``helideck bench web`` measures them: the simulator in
its own process, the FlightDaemon (driver, vision worker, control loop) and
the console in this event loop. The daemon's own control ticks are timed
(its rate meter is observed, not replaced) in quiet windows and in windows
where MJPEG and WebSocket clients connect and never read.
"""

from __future__ import annotations

import pytest

from daemon.bench.web import measure_console
from tests.conftest import REPO

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]


async def test_stalled_console_clients_do_not_delay_the_control_loop(settings):
    figures = await measure_console(settings, windows=3, window_s=2.5, requests=100, config_path=str(REPO / "config.toml"))
    print("\n", figures)
    assert figures["ticks_per_stalled_window"] > 0.8 * 2.5 * settings.control.rate_hz, "control loop lost ticks"
    assert figures["added_p99_ms"] < 5.0
    # A healthy viewer gets what the daemon makes (up to mjpeg_fps), stalled neighbours or not.
    assert figures["video_fps_to_viewer"] >= 0.8 * min(figures["video_fps_made_by_daemon"], settings.web.mjpeg_fps)
    assert figures["telemetry_hz"] >= 20.0
