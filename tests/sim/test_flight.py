"""Physical checks of the flight model, run in process far faster than real time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.ardrone2.navdata import CtrlState, DroneState
from drivers.simulator.physics import GRAVITY
from drivers.simulator.simulation import Simulation, SimulationError
from tests.sim.pilot import Pilot


@pytest.fixture
def pilot(settings) -> Pilot:
    return Pilot(Simulation(settings, "default", seed=4))


def test_take_off_reaches_about_one_metre_over_the_pad_and_hovers(pilot):
    nav = pilot.take_off()
    truth = pilot.sim.truth
    assert nav.ctrl_state == CtrlState.HOVERING and DroneState.FLYING in nav.state
    assert 0.85 < nav.flu.altitude < 1.2
    assert np.hypot(*truth.body_position_l[:2]) < 0.02


def test_hover_drift_below_ten_centimetres_per_minute_without_wind(pilot):
    pilot.take_off()
    pilot.fly(2.0)
    start = np.array(pilot.sim.truth.body_position_l)
    pilot.fly(60.0)
    drift = np.array(pilot.sim.truth.body_position_l) - start
    assert np.hypot(drift[0], drift[1]) < 0.1, drift
    assert abs(drift[2]) < 0.1, drift


def test_half_pitch_gives_half_the_tilt_limit_and_the_drag_limited_speed(pilot, settings):
    pilot.take_off()
    pilot.fly(4.0, flu=(0.0, 0.5, 0.0, 0.0))
    truth = pilot.sim.truth
    tilt_expected = 0.5 * math.radians(settings.sim.drone.euler_angle_max_deg)
    assert truth.body_rpy_w[1] == pytest.approx(tilt_expected, abs=math.radians(0.2))
    assert abs(truth.body_rpy_w[0]) < 1e-6
    terminal = GRAVITY * math.tan(tilt_expected) / settings.sim.flight.drag_per_s
    speed_4s = truth.body_velocity_w[0]
    # First-order approach to the drag-limited speed (the tilt lag costs a little).
    expected_4s = terminal * (1 - math.exp(-settings.sim.flight.drag_per_s * 4.0))
    assert speed_4s == pytest.approx(expected_4s, rel=0.1)
    assert abs(truth.body_velocity_w[1]) < 1e-6
    # Navdata agrees (optical flow: noisy, biased, relative to the deck).
    nav = pilot.fly(4.0, flu=(0.0, 0.5, 0.0, 0.0))
    assert nav.flu.pitch == pytest.approx(tilt_expected, abs=math.radians(1.0))
    assert nav.flu.vx == pytest.approx(pilot.sim.truth.body_velocity_w[0], abs=0.15)
    assert pilot.sim.truth.body_velocity_w[0] == pytest.approx(terminal, rel=0.1)


def test_roll_moves_right_and_yaw_turns_counter_clockwise(pilot):
    pilot.take_off()
    y0 = pilot.sim.truth.body_position_l[1]
    pilot.fly(2.0, flu=(0.5, 0.0, 0.0, 0.0))
    assert pilot.sim.truth.body_position_l[1] < y0 - 0.3  # FLU: positive roll lowers the right side
    yaw0 = pilot.sim.truth.body_rpy_l[2]
    pilot.fly(1.0, flu=(0.0, 0.0, 0.0, 0.3))
    assert pilot.sim.truth.body_rpy_l[2] > yaw0 + 0.3


def test_gaz_climbs_at_the_configured_vertical_speed(pilot, settings):
    pilot.take_off()
    z0 = pilot.sim.truth.body_position_l[2]
    pilot.fly(2.0, flu=(0.0, 0.0, 0.5, 0.0))
    climbed = pilot.sim.truth.body_position_l[2] - z0
    expected = 0.5 * settings.sim.drone.control_vz_max_mm / 1000 * (2.0 - settings.sim.flight.vz_tau_s)
    assert climbed == pytest.approx(expected, rel=0.1)


def test_emergency_cuts_the_motors_the_drone_falls_and_reports_emergency(pilot):
    pilot.take_off()
    pilot.fly(2.0, flu=(0.0, 0.0, 0.5, 0.0))
    pilot.fly(2.0)  # hover again: the fall starts from rest
    z0 = pilot.sim.truth.body_position_l[2]
    pilot.send(pilot.at.ref(takeoff=True, emergency=True))
    heights = []
    pilot.fly(0.3, every_tick=lambda sim: heights.append(sim.truth.body_position_l[2]), send=False)
    fallen = z0 - heights[-1]
    assert fallen == pytest.approx(0.5 * GRAVITY * 0.3**2, rel=0.15)  # free fall, a little drag
    nav = pilot.fly(1.5, send=False)
    assert DroneState.EMERGENCY in nav.state and DroneState.FLYING not in nav.state
    assert pilot.sim.truth.body_position_l[2] == pytest.approx(pilot.sim.settings.sim.flight.rest_height, abs=0.01)  # on the deck
    assert nav.ctrl_state == CtrlState.DEFAULT
    # Holding the bit does not toggle again; releasing and setting it again clears the emergency on the deck.
    pilot.fly(0.5, takeoff=False)
    pilot.send(pilot.at.ref(takeoff=False, emergency=True))
    nav = pilot.fly(0.5, takeoff=False)
    assert DroneState.EMERGENCY not in nav.state and nav.ctrl_state == CtrlState.LANDED


def test_watchdog_no_commands_for_two_seconds_makes_it_hover(pilot):
    pilot.take_off()
    pilot.fly(2.0, flu=(0.0, 0.6, 0.0, 0.0))
    assert pilot.sim.truth.ctrl_state == "FLYING"
    nav = pilot.fly(1.8, send=False)  # silent, but within the 2 s allowance: still obeying the last PCMD
    assert DroneState.COM_WATCHDOG not in nav.state and pilot.sim.truth.ctrl_state == "FLYING"
    nav = pilot.fly(0.4, send=False)
    assert DroneState.COM_WATCHDOG in nav.state and pilot.sim.truth.ctrl_state == "HOVERING"
    pilot.fly(6.0, send=False)
    assert np.hypot(*pilot.sim.truth.body_velocity_l[:2]) < 0.05
    assert DroneState.FLYING in pilot.fly(0.1).state  # a command clears the watchdog; still flying


def test_old_sequence_numbers_are_dropped_and_one_restarts_the_count(pilot):
    pilot.setup()
    pilot.send(b"AT*REF=100,290718208\r")  # take off with sequence 100
    pilot.sim.step(0.5)
    pilot.send(b"AT*REF=50,290717696\r")  # land, but older: dropped
    pilot.sim.step(0.5)
    assert pilot.sim.truth.ctrl_state == "TAKEOFF" and pilot.sim.stats.dropped_old == 1
    pilot.send(b"AT*REF=1,290717696\r")  # 1 restarts the count: accepted
    pilot.sim.step(0.05)
    assert pilot.sim.truth.ctrl_state == "LANDING"


def test_malformed_commands_are_counted_and_ignored(pilot):
    pilot.send(b"AT*PCMD=5,1,2,3\rAT*REF=x\rgarbage\r\xff\xfe\r")
    pilot.send(b"AT*CONFIG=9,\"control:euler_angle_max\",\"9.9\"\r")
    assert pilot.sim.stats.malformed >= 1 and pilot.sim.stats.bad_config == 1
    assert pilot.sim.limits.euler_angle_max == pytest.approx(math.radians(12.0), rel=1e-5)
    pilot.send(b"AT*CONFIG=10,\"control:euler_angle_max\",\"0.1\"\r")
    assert pilot.sim.limits.euler_angle_max == pytest.approx(0.1)
    with pytest.raises(SimulationError, match="whole number"):
        pilot.sim.step(0.0123)


def test_landed_drone_rides_the_moving_deck_and_ultrasound_sees_deck_or_sea(settings):
    from drivers.simulator.scenario import load_scenario, parse_scenario

    base = load_scenario("rough").model_dump()
    base["start"] = {"position": [0.0, 0.0, 0.0], "flying": False}
    base["drone_config"] = {"control:altitude_max": "10000"}  # else the 3 m ceiling over the sea pulls it down
    base["wind"] = {"speed": 0.0}
    sim = Simulation(settings, parse_scenario(base), seed=2)
    pilot = Pilot(sim)
    pilot.setup()
    world = []
    pilot.fly(3.0, takeoff=False, every_tick=lambda s: world.append(s.truth.body_position_w))
    assert np.ptp(np.array(world)[:, 2]) > 0.3  # the deck heaves it
    assert np.allclose(sim.truth.body_position_l[:2], (0.0, 0.0), atol=1e-9)  # but it stays on the pad
    nav = pilot.fly(5.0)  # take off from the rolling deck
    assert nav.ctrl_state in (CtrlState.HOVERING, CtrlState.FLYING)
    over_deck = nav.flu.altitude
    deck = sim.scenario.deck
    # Fly sideways off the deck: the ultrasound now measures down to the sea, a freeboard further.
    for _ in range(40):
        nav = pilot.fly(0.25, flu=(-1.0, 0.0, 0.0, 0.0))
        if sim.truth.surface == "sea":
            break
    assert sim.truth.surface == "sea"
    assert nav.flu.altitude > over_deck + 0.5 * sim.scenario.ship.freeboard
    assert abs(sim.truth.body_position_l[1]) > deck.width / 2


def test_ship_motion_velocities_are_the_derivatives_of_its_pose():
    from drivers.simulator.ship import ShipMotion, ShipMotionSpec

    for turn_rate in (0.0, 0.05, -0.03):  # straight, turning to port, to starboard
        ship = ShipMotion(ShipMotionSpec(surge_speed=2.0, heading=0.7, turn_rate=turn_rate, freeboard=4.0, heave_amplitude=0.5, roll_amplitude=0.1, pitch_amplitude=0.05))
        for t in (0.0, 1.3, 7.9):
            pose, before, after = ship.pose(t), ship.pose(t - 1e-5), ship.pose(t + 1e-5)
            assert pose.velocity == pytest.approx((after.position - before.position) / 2e-5, abs=1e-6)
            omega_hat = (after.rotation - before.rotation) / 2e-5 @ pose.rotation.T
            assert pose.angular_velocity == pytest.approx([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]], abs=1e-6)
            assert pose.rotation.T @ pose.rotation == pytest.approx(np.eye(3))
            assert pose.yaw == pytest.approx(0.7 + turn_rate * t)


def test_a_turning_ship_sails_a_circle_of_radius_speed_over_turn_rate():
    from drivers.simulator.ship import ShipMotion, ShipMotionSpec

    ship = ShipMotion(ShipMotionSpec(surge_speed=3.0, heading=0.0, turn_rate=np.radians(3.0)))
    radius = 3.0 / np.radians(3.0)  # 57.3 m
    half_turn = ship.pose(60.0)  # 180° at 3°/s: abeam, one diameter to port, heading reversed
    assert half_turn.position[:2] == pytest.approx([0.0, 2 * radius], abs=1e-6)
    assert half_turn.velocity[:2] == pytest.approx([-3.0, 0.0], abs=1e-6)
    assert ship.pose(120.0).position[:2] == pytest.approx([0.0, 0.0], abs=1e-6)


def test_low_battery_sets_its_bit_then_lands_and_refuses_take_off(settings):
    from drivers.simulator.scenario import parse_scenario

    scenario = parse_scenario({"name": "tired", "start": {"position": [0.0, 0.0, 1.0], "flying": True, "battery_percent": 5.5}})
    pilot = Pilot(Simulation(settings, scenario, seed=1))
    pilot.setup()
    nav = pilot.fly(1.0)
    assert DroneState.BATTERY_LOW in nav.state and nav.ctrl_state == CtrlState.HOVERING
    pilot.fly(4.0)  # 8 %/min: below the 5 % critical level after ~3.75 s
    assert pilot.sim.truth.ctrl_state in ("LANDING", "LANDED")
    nav = pilot.fly(4.0)
    assert nav.ctrl_state == CtrlState.LANDED
    nav = pilot.fly(2.0)  # still asking to take off: refused
    assert nav.ctrl_state == CtrlState.LANDED and DroneState.FLYING not in nav.state


def test_motion_blur_follows_speed_over_the_deck(settings):
    pilot = Pilot(Simulation(settings, "default", seed=4))
    pilot.take_off()
    assert np.hypot(*pilot.sim.capture().effects.blur_px) < 0.5  # hovering: sharp
    pilot.fly(4.0, flu=(0.0, 1.0, 0.0, 0.0))  # by now past the bow, over the sea: 4 m down, slower in the image
    assert pilot.sim.truth.surface == "sea"
    request = pilot.sim.capture()
    speed = pilot.sim.truth.body_velocity_l[0]
    height = pilot.sim.truth.height_above_surface + pilot.sim.camera.offset[2]
    expected = pilot.sim.camera.fy * speed / height * settings.sim.video.exposure_ms / 1000.0
    # Forward flight: the deck streams down the image (nose at the top), about speed·f/height·exposure pixels.
    assert request.effects.blur_px[1] == pytest.approx(expected, rel=0.25)
    assert abs(request.effects.blur_px[0]) < 0.3 * abs(request.effects.blur_px[1])


def test_closed_form_rotation_matches_the_shared_frames_module():
    from drivers.simulator.ship import rotation_rpy
    from estimation.frames import body_to_pad

    rng = np.random.default_rng(0)
    for roll, pitch, yaw in rng.uniform(-3, 3, (20, 3)):
        assert rotation_rpy(roll, pitch, yaw) == pytest.approx(body_to_pad(roll, pitch, yaw), abs=1e-12)
