"""When the control loop ticks: the absolute schedule, ticks woken by a fix, the bound on the rate (issue 10 item 5).

:class:`TickSchedule` is pure arithmetic on the daemon clock; the last test
runs ``helideck bench latency`` briefly on the real daemon and simulator and
checks what it reports, not how fast this machine is.
"""

from __future__ import annotations

import pytest

from daemon.components.control import TickSchedule

RATE_HZ, MAX_HZ = 30.0, 120.0
PERIOD = 1.0 / RATE_HZ


def test_scheduled_ticks_keep_an_absolute_schedule():
    schedule = TickSchedule(RATE_HZ, MAX_HZ, start_t=10.0)
    assert schedule.ticked(10.0, 10.001) == pytest.approx(10.0 + PERIOD)
    # A tick 5 ms late does not move the ones after it.
    assert schedule.ticked(10.0 + PERIOD + 0.005, 10.0 + PERIOD + 0.006) == pytest.approx(10.0 + 2 * PERIOD)


def test_after_a_stall_the_schedule_restarts_instead_of_bursting():
    schedule = TickSchedule(RATE_HZ, MAX_HZ, start_t=0.0)
    schedule.ticked(0.0, 0.0)
    assert schedule.ticked(PERIOD, 1.0) == pytest.approx(1.0)  # a 1 s pause: no 30 ticks back to back
    assert schedule.ticked(1.0, 1.001) == pytest.approx(1.0 + PERIOD)


def test_a_woken_tick_moves_the_next_scheduled_one_a_period_after_itself():
    schedule = TickSchedule(RATE_HZ, MAX_HZ, start_t=0.0)
    schedule.ticked(0.0, 0.0)  # next due at one period
    woken = 0.012  # a fix arrived 12 ms after the last tick
    assert schedule.ticked(woken, woken + 0.001) == pytest.approx(woken + PERIOD)
    assert schedule.earliest(woken) == pytest.approx(woken + 1.0 / MAX_HZ)


def test_a_new_fix_after_a_tick_without_one_is_acted_on_at_once():
    schedule = TickSchedule(RATE_HZ, MAX_HZ, start_t=0.0)
    schedule.ticked(0.0, 0.001)  # a scheduled tick, no fix in it
    assert schedule.earliest(0.0, fix_waiting=True) == pytest.approx(0.0)
    assert schedule.earliest(0.0) == pytest.approx(1.0 / MAX_HZ), "a command wake-up still waits for the bound"
    schedule.ticked(0.002, 0.003, carried_fix=True)
    assert schedule.earliest(0.002, fix_waiting=True) == pytest.approx(0.002 + 1.0 / MAX_HZ), "fix after fix: the bound holds"


def test_the_rate_bound_is_never_below_the_control_rate():
    assert TickSchedule(RATE_HZ, 10.0, start_t=0.0).earliest(1.0) == pytest.approx(1.0 + PERIOD)


@pytest.mark.slow
@pytest.mark.timeout(240)
async def test_latency_bench_reports_each_stage_and_a_bounded_control_rate(settings):
    from daemon.bench.latency import measure

    # The simulator at the usual nice 10, not the bench's 19: on a busy test machine 19 starved it past the
    # driver's 2 s command timeout (this test checks what the bench reports, not how fast the machine is).
    figures = await measure(settings, None, 4.0, ["on_fix", "ticks"], sim_nice=10)
    print(figures)
    assert len(figures["load_average_1_5_15"]["before"]) == 3 and figures["cpus"] >= 1
    for mode in ("on_fix", "ticks"):
        result = figures[mode]
        assert result["camera_to_command"]["n"] >= 5, "fixes must reach the control loop while hovering over the pad"
        assert all(result[stage]["p50_ms"] >= 0.0 for stage in ("frame_to_fix", "fix_to_command", "worker_cpu_per_frame"))
        assert result["camera_to_command"]["max_ms"] >= result["frame_to_fix"]["p50_ms"]
        # Bounded: never more ticks than [daemon] control_max_hz allows (2 % for the clock's granularity).
        assert result["control_hz"] <= 1.02 * settings.daemon.control_max_hz
    assert figures["ticks"]["control_hz"] <= 1.02 * settings.control.rate_hz, "without control_on_fix the loop ticks at rate_hz only"
