"""The vision job gets the navdata attitude at the frame's *capture* (reception − video latency), not at arrival."""

from __future__ import annotations

import dataclasses
import math

import pytest

from daemon.core import FlightCore
from daemon.components.video import frame_meta
from tests.flight.test_core import nav


def _rolling_core(settings, until=3.0):
    """Navdata at 200 Hz from a drone rolling back and forth (1 Hz, ±0.2 rad): the attitude changes a lot in 100 ms."""
    core = FlightCore(settings)
    t = 0.0
    while t <= until:
        packet = nav(t)
        flu = dataclasses.replace(packet.flu, roll=0.2 * math.sin(2 * math.pi * t), pitch=-0.1 * math.sin(2 * math.pi * t))
        core.on_navdata(dataclasses.replace(packet, flu=flu), t)
        t = round(t + 0.005, 6)
    return core


def test_frame_meta_carries_the_attitude_at_capture_time(settings):
    core = _rolling_core(settings, until=2.05)  # navdata up to the frame's arrival, as in flight
    latency = settings.ekf.video_latency_s
    assert latency > 0.05
    received = 2.05
    meta = frame_meta(core, 42, received, latency)
    capture = received - latency
    assert meta.frame_number == 42 and meta.capture_t == received  # the reception stamp: the core subtracts the latency itself
    assert meta.roll == pytest.approx(0.2 * math.sin(2 * math.pi * capture), abs=0.01)
    assert meta.pitch == pytest.approx(-0.1 * math.sin(2 * math.pi * capture), abs=0.01)
    assert abs(meta.roll - 0.2 * math.sin(2 * math.pi * received)) > 0.05  # the arrival attitude would be far off


def test_frame_meta_before_any_navdata_is_level(settings):
    meta = frame_meta(FlightCore(settings), 1, 0.5, settings.ekf.video_latency_s)
    assert (meta.roll, meta.pitch) == (0.0, 0.0)
