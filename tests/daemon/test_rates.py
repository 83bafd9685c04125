"""The console's rates: events in a window over the window's length, never the inverse of one interval."""

from __future__ import annotations

import pytest

from daemon.components.rates import RateMeter, rate_over_window


def test_two_events_almost_at_once_are_two_events_in_the_window_not_a_million_per_second():
    meter = RateMeter(window_s=2.0)
    meter.tick(10.0)
    meter.tick(10.000001)
    assert meter.rate(10.000002) == pytest.approx(1.0)  # 2 events / 2 s


def test_a_steady_stream_reads_its_rate_and_a_stopped_one_reads_zero():
    meter = RateMeter(window_s=2.0)
    for i in range(300):  # 30 Hz for 10 s
        meter.tick(i / 30.0)
    assert meter.rate(299 / 30.0) == pytest.approx(30.0, abs=0.5)
    assert meter.rate(299 / 30.0 + 2.0) == 0.0


def test_a_stream_that_began_within_the_window_reads_low_until_the_window_is_full():
    times = [i / 30.0 for i in range(30)]  # began 1 s ago
    assert rate_over_window(times, 29 / 30.0, 2.0) == pytest.approx(15.0)
    assert rate_over_window(times, 29 / 30.0, 1.0) == pytest.approx(30.0)
