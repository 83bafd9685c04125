"""PID saturation, anti-windup, frame rotation, set-point limits; the thesis planner's waypoints and timing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daemon.control.guidance import GuidanceKind
from daemon.control.pid import AxisPid, Move, PositionController, Setpoint, validate_setpoint
from daemon.control.settings import PidGains
from daemon.control.thesis_planner import ThesisPlanner
from daemon.interface import SetPointOutOfRange
from estimation.fused import EstimateSource, FusedEstimate


def test_table_4_2_gains_in_si(settings):
    c = settings.control
    assert (c.x.kp, c.x.ki, c.x.kd) == (0.7, 0.001, 0.5)
    assert c.yaw.kp == pytest.approx(0.01 * 180 / math.pi, rel=1e-3)  # thesis gain was per degree


def test_output_saturates():
    pid = AxisPid(PidGains(kp=0.7, ki=0.001, kd=0.5), output_limit=0.6, integral_limit=0.2)
    assert pid.update(10.0, 0.0, 0.03) == pytest.approx(0.6)
    assert pid.update(-10.0, 0.0, 0.03) == pytest.approx(-0.6)


def test_anti_windup_stops_integrating_while_saturated():
    pid = AxisPid(PidGains(kp=0.7, ki=0.5, kd=0.0), output_limit=0.6, integral_limit=0.2)
    for _ in range(1000):  # 30 s far away: saturated the whole time
        pid.update(5.0, 0.0, 0.03)
    assert pid.integral == 0.0
    # Once back near the set-point there is no wound-up overshoot to unwind.
    assert pid.update(0.0, 0.0, 0.03) == pytest.approx(0.0)


def test_integral_clamped():
    pid = AxisPid(PidGains(kp=0.0, ki=0.5, kd=0.0), output_limit=1.0, integral_limit=0.2)
    for _ in range(1000):
        out = pid.update(0.5, 0.0, 0.03)
    assert out == pytest.approx(0.2)


def _move(settings, yaw, target=(1.0, 0.0, 1.0)):
    ctrl = PositionController(settings.control)
    return ctrl.update(0.0, Setpoint(target, yaw), np.array([0.0, 0.0, 1.0]), np.zeros(3), yaw)


def test_pad_frame_error_rotated_into_body_commands(settings):
    # Target 1 m ahead along +x_L.
    m = _move(settings, 0.0)
    assert m.pitch > 0 and m.roll == pytest.approx(0.0)  # nose along the arrow: pitch forward
    m = _move(settings, math.pi / 2)
    assert m.roll > 0 and m.pitch == pytest.approx(0.0, abs=1e-12)  # nose along +y_L: +x_L is to the right
    m = _move(settings, -math.pi / 2)
    assert m.roll < 0  # nose along -y_L: +x_L is to the left
    m = _move(settings, 0.0, target=(0.0, 1.0, 1.0))
    assert m.roll < 0  # +y_L is left: positive roll would move right


def test_climb_and_yaw_signs(settings):
    ctrl = PositionController(settings.control)
    m = ctrl.update(0.0, Setpoint((0.0, 0.0, 2.0), 0.3), np.array([0.0, 0.0, 1.0]), np.zeros(3), 0.0)
    assert m.gaz > 0 and m.yaw > 0  # climb; counter-clockwise toward +0.3 rad


def test_setpoint_limits_name_the_axis(settings):
    with pytest.raises(SetPointOutOfRange) as err:
        validate_setpoint(Setpoint((0.0, 0.0, 50.0)), settings.control)
    assert err.value.field == "z"
    validate_setpoint(Setpoint((1.0, -1.0, 2.0)), settings.control)


def test_move_rejects_out_of_range():
    with pytest.raises(ValueError, match="pitch"):
        Move(0.0, 1.5, 0.0, 0.0)


def _est(t, position):
    return FusedEstimate(t, np.array(position, dtype=float), np.zeros(3), 0.0, np.eye(7) * 1e-4, EstimateSource.VISION, 0.05)


def test_thesis_planner_waypoints_speed_rate_and_land(settings):
    planner = ThesisPlanner(settings.planner)
    start = np.array([1.0, 2.0, 3.5])
    setpoints = []
    t = 0.0
    position = start.copy()
    guidance = planner.step(t, _est(t, position))
    while guidance.kind is not GuidanceKind.LAND and t < 60:
        setpoints.append((t, np.array(guidance.setpoint.position)))
        position = np.array(guidance.setpoint.position)  # a perfect follower
        t += 1 / 30
        guidance = planner.step(t, _est(t, position))
    # Published at 10 Hz: set-points change only every 0.1 s.
    changes = [ts for (ts, a), (_, b) in zip(setpoints, setpoints[1:]) if not np.allclose(a, b)]
    assert np.allclose(np.diff(changes), 0.1, atol=1 / 30 + 1e-6)
    # 0.4 m/s far from the waypoint: 0.04 m per 0.1 s step.
    first = setpoints[0][1]
    step = next(b for _, b in setpoints if not np.allclose(b, first))
    assert np.linalg.norm(step - first) == pytest.approx(0.04, rel=1e-6)
    # Via (0, 0, 2), slowing down inside 1 m, then (0, 0, 0.3), then land.
    states = [tr.to_state for tr in planner.transitions]
    assert states == ["WAYPOINT_1", "WAYPOINT_2", "LAND"]
    passed_wp1 = min(np.linalg.norm(p - [0, 0, 2.0]) for _, p in setpoints)
    assert passed_wp1 < 0.01
    assert np.linalg.norm(setpoints[-1][1] - [0, 0, 0.3]) < 0.011
    steps = [np.linalg.norm(b - a) for (_, a), (_, b) in zip(setpoints, setpoints[1:]) if not np.allclose(a, b)]
    assert min(steps) < 0.01  # slowed down near the waypoints
    assert 10 < t < 40  # ~3.9 m at 0.4 m/s plus slow-downs


def test_thesis_planner_waits_for_the_drone_to_reach_the_waypoint(settings):
    planner = ThesisPlanner(settings.planner)
    t = 0.0
    for _ in range(600):  # the drone never moves: the planner must not move on
        planner.step(t, _est(t, [1.0, 2.0, 3.5]))
        t += 0.05
    assert planner.waypoint_index == 0 and not planner.finished


def test_a_turned_pad_frame_turns_the_integrals_with_it(settings):
    controller = PositionController(settings.control.autonomous)
    for k in range(60):  # a steady error along x builds the x integral (the push against a wind)
        controller.update(k / 30, Setpoint((0.1, 0.0, 1.0)), np.array([0.0, 0.0, 1.0]), np.zeros(3), 0.0)
    ix = controller.x.integral
    assert ix > 0 and controller.y.integral == 0.0
    controller.turn_frame(math.pi / 2)  # the estimator restarted with the frame a quarter turn round
    assert controller.x.integral == pytest.approx(0.0, abs=1e-12) and controller.y.integral == pytest.approx(ix)
