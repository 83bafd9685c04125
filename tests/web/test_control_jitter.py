"""The real daemon's control loop keeps its beat while console clients stall.

Real parts only, as ``helideck bench web`` measures them: the simulator in
its own process, the FlightDaemon (driver, vision worker, control loop) and
the console in this event loop. Quiet windows alternate with windows where
MJPEG and WebSocket clients connect and never read. What must hold on any
machine: the loop never holds itself up (a metronome beside it reads the
loop thread's scheduler accounting, so waiting for a core does not count),
the control loop ticks as often as in the quiet windows, and healthy
clients get what the daemon makes. The added tick delay in milliseconds
(issue 6: < 5 ms) is the benchmark's figure (``added_p99_ms``).
"""

from __future__ import annotations

import pytest

from daemon.bench.web import measure_console
from tests.conftest import REPO
from tests.metronome import Metronome

pytestmark = [pytest.mark.realtime, pytest.mark.slow, pytest.mark.timeout(180)]


async def test_stalled_console_clients_do_not_hold_up_the_control_loop(settings):
    spans: list[tuple[float, float, float]] = []
    async with Metronome(0.005, whole_process=True) as beat:  # the daemon's decoder thread shares the GIL
        figures = await measure_console(settings, windows=3, window_s=2.5, requests=100, config_path=str(REPO / "config.toml"), on_windows=spans.extend)
    own = max(beat.own_stall_between(stalled, end) for _, stalled, end in spans)
    print("\n", figures, f"\nloop's own stall in the stalled windows: {own * 1000:.0f} ms (late by up to {max(beat.stall_between(s, e) for _, s, e in spans) * 1000:.0f} ms)")
    # A send that blocked on a stalled socket would hold the loop for [web] send_timeout_s; 100 ms of the loop's own
    # stall (waiting for a core excluded, its own or that of a thread holding the GIL) leaves room for a busy
    # machine's slower callbacks.
    assert own < min(0.1, settings.web.send_timeout_s), f"the loop held itself up for {own * 1000:.0f} ms while clients stalled"
    # The control loop's absolute schedule gives as many ticks with stalled clients as without (windows alternate,
    # so other processes' load falls on both kinds alike): a quarter less would be over half a second of lost ticks.
    assert figures["ticks_per_stalled_window"] >= 0.75 * figures["ticks_per_quiet_window"], "control loop lost ticks"
    # Healthy clients get what the daemon makes: video up to mjpeg_fps, telemetry as fast as it is published.
    # The viewer reads in this same loop and, on a busy machine, skips to the newest frame rather than queue;
    # a hub held up by the stalled clients would starve it outright, hence half.
    assert figures["video_fps_to_viewer"] >= 0.5 * min(figures["video_fps_made_by_daemon"], settings.web.mjpeg_fps)
    assert figures["telemetry_hz"] >= 0.8 * figures["telemetry_published_hz"], "telemetry did not reach a healthy client"
