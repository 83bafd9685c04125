"""FlightCore: safety rules by timestamps, modes, commands and the snapshot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daemon.core import FlightCore
from daemon.interface import CommandRejected, Mode, SetPointOutOfRange
from drivers.ardrone2.navdata import CtrlState, DroneState, FluState, Navdata
from estimation.vision_types import Features, PoseEstimate, VisionResult


def nav(t, ctrl=CtrlState.HOVERING, battery=80, v=(0.0, 0.0, 0.0), yaw=0.0, altitude=1.0):
    flu = FluState(roll=0.0, pitch=0.0, yaw=yaw, vx=v[0], vy=v[1], vz=v[2], altitude=altitude)
    state = DroneState(1) if ctrl in (CtrlState.FLYING, CtrlState.HOVERING) else DroneState(0)
    return Navdata(0x55667788, state, int(t * 100), 0, {}, 0, received_at=t, flu=flu, ctrl_state=ctrl, fly_state=0, battery_percent=battery)


def vision(t, position=(0.0, 0.0, 1.0), yaw=0.0, std=0.01):
    est = PoseEstimate(t, *position, yaw, np.diag([std**2, std**2, std**2, 0.01**2]), ("fused",))
    return VisionResult(est, {"ellipse": est}, Features(), "default", "fused")


def no_pad():
    return VisionResult(None, {"ellipse": None}, Features(), "default", None, note="no pad")


def hovering_core(settings, until=2.0, position=(0.0, 0.0, 1.0)):
    """A core fed 30 Hz navdata and vision up to ``until``; returns (core, t)."""
    core = FlightCore(settings)
    t = 0.0
    while t < until:
        core.on_navdata(nav(t), t)
        core.on_vision(vision(t, position), t + 0.02)  # stamped at frame reception; the core subtracts the video latency
        core.tick(t)
        t = round(t + 1 / 30, 6)
    return core, t


def test_navdata_loss_hover_then_land(settings):
    core, t = hovering_core(settings)
    core.set_setpoint((0.0, 0.0, 1.0), t=t)
    last = t - 1 / 30
    assert core.tick(last + 0.4).move is not None  # 0.4 s: still flying on the PID
    a = core.tick(last + 0.55)
    assert a.hover and a.move is None and any("navdata lost" in r for r in a.reasons)
    a = core.tick(last + 3.05)
    assert a.land and any("land: navdata lost" in r for r in a.reasons)
    assert not core.tick(last + 3.1).land  # the land command is sent once, then held
    kinds = [(tr.kind, tr.to_state) for tr in core.transitions if tr.kind == "safety"]
    assert kinds[0][1].startswith("hover") and kinds[1][1].startswith("land")


def test_navdata_back_clears_the_hover(settings):
    core, t = hovering_core(settings)
    core.set_setpoint((0.0, 0.0, 1.0), t=t)
    assert core.tick(t + 0.6).hover
    core.on_navdata(nav(t + 0.65), t + 0.65)
    assert core.tick(t + 0.66).move is not None
    assert core.transitions[-1].reason == "condition cleared"


def test_low_battery_lands(settings):
    core, t = hovering_core(settings)
    core.on_navdata(nav(t, battery=5), t)
    a = core.tick(t)
    assert a.land and "battery" in a.reasons[-1]


def test_low_battery_refuses_takeoff(settings):
    core = FlightCore(settings)
    core.on_navdata(nav(0.0, ctrl=CtrlState.LANDED, battery=5), 0.0)
    with pytest.raises(CommandRejected, match="battery"):
        core.takeoff(0.0)


def test_manual_dead_man_hovers_when_pad_lost(settings):
    core, t = hovering_core(settings)
    core.manual_sticks(0.5, 0.0, 0.0, 0.0, t)
    a = core.tick(t)
    assert a.move is not None and a.move.pitch > 0
    # The pad leaves the image: vision keeps running but reports nothing.
    t_lost = t
    while t < t_lost + 1.5:
        core.on_navdata(nav(t), t)
        core.on_vision(no_pad(), t)
        core.manual_sticks(0.5, 0.0, 0.0, 0.0, t)
        a = core.tick(t)
        t += 1 / 30
    assert a.hover and a.move is None
    assert "dead-man" in core.snapshot(t).warnings[0]


def test_manual_sticks_timeout_hovers(settings):
    core, t = hovering_core(settings)
    core.manual_sticks(0.0, 0.5, 0.0, 0.0, t)
    assert core.tick(t).move.roll < 0  # stick left → move left → negative roll
    core.on_navdata(nav(t + 0.4), t + 0.4)
    assert core.tick(t + 0.6).hover


def test_emergency_is_immediate_and_final(settings):
    core, t = hovering_core(settings)
    a = core.emergency(t)
    assert a.emergency
    assert core.mode is Mode.EMERGENCY
    a = core.tick(t + 0.03)
    assert not a.emergency and a.move is None and not a.land
    with pytest.raises(CommandRejected):
        core.external_velocity(0.1, 0, 0, 0, 0.3, t)
    with pytest.raises(CommandRejected):
        core.start_landing("autonomous", t)


def test_setpoint_mode_flies_toward_the_setpoint_and_limits_hold(settings):
    core, t = hovering_core(settings)
    core.set_setpoint((1.0, 0.0, 1.0), t=t)
    assert core.mode is Mode.SETPOINT
    assert core.tick(t).move.pitch > 0
    with pytest.raises(SetPointOutOfRange) as err:
        core.set_setpoint((0.0, 9.0, 1.0), t=t)
    assert err.value.field == "y"
    assert core.setpoint.position == (1.0, 0.0, 1.0)  # the bad one did not replace it


def test_sticks_move_the_setpoint_in_setpoint_mode(settings):
    core, t = hovering_core(settings)
    core.set_setpoint((0.0, 0.0, 1.0), t=t)
    for _ in range(30):
        core.on_navdata(nav(t), t)
        core.manual_sticks(0.0, 0.0, 1.0, 0.0, t)
        core.tick(t)
        t += 1 / 30
    assert core.setpoint.position[2] == pytest.approx(1.0 + settings.control.stick_speed * 29 / 30, abs=0.02)


def test_external_velocity_expires_and_is_limited(settings):
    core, t = hovering_core(settings)
    core.external_velocity(0.5, 0.0, 0.0, 0.0, 0.3, t)
    assert core.mode is Mode.EXTERNAL
    assert core.tick(t).move.pitch > 0
    assert core.tick(t + 0.31).hover  # expired: hover, never a lingering command
    with pytest.raises(SetPointOutOfRange) as err:
        core.external_velocity(5.0, 0.0, 0.0, 0.0, 0.3, t)
    assert err.value.field == "vx"


def test_autoland_vision_loss_never_lands_blind(settings):
    core, t = hovering_core(settings, position=(0.0, 0.0, 1.0))
    core.start_landing("autonomous", t)
    # Vision stops; navdata continues. The prediction is flown on until its std has grown too large.
    sent_land = False
    for _ in range(300):
        core.on_navdata(nav(t), t)
        a = core.tick(t)
        sent_land |= a.land
        t += 1 / 30
    assert not sent_land
    planner = [tr for tr in core.transitions if tr.kind == "planner"]
    assert any(tr.to_state == "GO_AROUND" and "pad out of view" in tr.reason for tr in planner)


def test_autoland_lands_when_centred_and_low(settings):
    core = FlightCore(settings)
    t = 0.0
    z = 1.0
    core.on_navdata(nav(t), t)
    core.on_vision(vision(t, (0.0, 0.0, z)), t)
    core.start_landing("autonomous", t)
    landed_at = None
    while t < 30 and landed_at is None:
        a = core.tick(t)
        if a.land:
            landed_at = t
        # a crude drone: gaz is vertical speed at 0.7 m/s full scale
        if a.move is not None:
            z += a.move.gaz * 0.7 / 30
        t += 1 / 30
        core.on_navdata(nav(t, v=(0, 0, a.move.gaz * 0.7 if a.move else 0.0), altitude=z), t)
        core.on_vision(vision(t + 0.1, (0.0, 0.0, z)), t + 0.1)
    assert landed_at is not None
    assert z < settings.landing.final_height + 0.05
    snap = core.snapshot(t)
    assert snap.phase == "FINAL" and snap.fused is not None and snap.fused.covariance.shape == (7, 7)


def test_bad_navdata_and_bad_vision_are_ignored_not_raised(settings):
    core, t = hovering_core(settings)
    broken = Navdata(0x55667788, DroneState(1), 1, 0, {}, 0, flu=FluState(math.nan, 0, 0, 0, 0, 0, 1.0), ctrl_state=CtrlState.HOVERING, battery_percent=80)
    core.on_navdata(broken, t)
    bad = PoseEstimate(t, math.inf, 0.0, 1.0, 0.0, np.eye(4), ("fused",))
    core.on_vision(VisionResult(bad, {}, Features(), "default", "fused"), t)
    assert core.navdata_ignored == 1 and core.vision_rejected == 1
    assert core.tick(t).reasons is not None


def test_tick_never_raises(settings):
    core, t = hovering_core(settings)
    core.set_setpoint((0.0, 0.0, 1.0), t=t)
    core.controller = None  # sabotage: the tick must still return an action
    a = core.tick(t)
    assert a.hover and "flight core error" in a.reasons[0]


def test_search_before_the_pad_was_ever_seen_flies_a_dead_reckoned_spiral(settings):
    core = FlightCore(settings)
    t = 0.0
    position = np.array([0.0, 0.0, 2.0])  # a crude drone in its own local frame (yaw 0)
    moves = []
    while t < 20.0:
        v = np.zeros(3)
        a = core.tick(t) if t > 0 else None
        if t == 0.0:
            core.on_navdata(nav(t, altitude=position[2] - 0.05), t)
            core.start_landing("autonomous", t)
            a = core.tick(t)
        if a.move is not None:
            v = np.array([a.move.pitch, -a.move.roll, a.move.gaz * 0.7])  # tilt fraction ≈ speed, gaz = vz
            moves.append(a.move)
        position = position + v / 30
        t += 1 / 30
        core.on_navdata(nav(t, v=tuple(v), altitude=position[2] - 0.05), t)
    assert core.phase == "SEARCH"
    assert position[2] > settings.landing.search_height - 0.3  # climbed for a wider view
    assert np.hypot(*position[:2]) > 0.3  # and left the start to sweep the deck
    assert any(abs(m.pitch) > 0.05 or abs(m.roll) > 0.05 for m in moves)


def test_takeoff_after_an_automated_landing_does_not_land_again(settings):
    core, t = hovering_core(settings)
    core.start_landing("thesis", t)
    core.planner._done = True  # the planner has landed the drone
    assert core.tick(t).land
    core.on_navdata(nav(t, ctrl=CtrlState.LANDED), t)
    core.takeoff(t)
    assert core.mode is Mode.MANUAL
    a = core.tick(t + 0.03)
    assert a.takeoff and not a.land
    core.on_navdata(nav(t + 0.5), t + 0.5)
    assert not core.tick(t + 0.5).land


def test_setpoint_mode_without_an_estimate_hovers_cleanly_under_live_sticks(settings):
    core = FlightCore(settings)
    t = 0.0
    for _ in range(10):  # navdata only: no pad ever seen, so nothing to hold at
        core.on_navdata(nav(t), t)
        t = round(t + 1 / 30, 6)
    core.set_mode(Mode.SETPOINT, t)
    assert core.setpoint is None
    for _ in range(3):  # from the second tick on the sticks would move the (missing) set-point
        core.on_navdata(nav(t), t)
        core.manual_sticks(0.0, 0.0, 1.0, 0.0, t)
        actions = core.tick(t)
        t = round(t + 1 / 30, 6)
    assert actions.hover and actions.move is None
    assert actions.reasons == ("set-point: no estimate, hovering",), actions.reasons  # not a failed tick's error
