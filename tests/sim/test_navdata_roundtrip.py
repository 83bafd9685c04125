"""Our driver's parser reads the simulator's packets and gets the simulator's truth back (both sides honest)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.ardrone2.navdata import CtrlState, DemoOption, DroneState, parse_navdata
from drivers.simulator.simulation import Simulation
from estimation.frames import body_to_pad, rot_z
from tests.sim.pilot import Pilot


@pytest.fixture
def quiet_settings(settings):
    """Sensors without noise or bias, so navdata must equal the truth up to float32 and mm rounding."""
    sensors = settings.sim.sensors.model_copy(update={
        "attitude_noise_deg": 0.0, "attitude_bias_deg": 0.0, "yaw_drift_deg_per_min": 0.0, "velocity_noise": 0.0,
        "velocity_bias": 0.0, "accel_bias_mg": 0.0, "accel_noise_mg": 0.0, "gyro_noise_deg_s": 0.0, "altitude_noise": 0.0,
        "sea_altitude_noise": 0.0,
    })
    return settings.model_copy(update={"sim": settings.sim.model_copy(update={"sensors": sensors})})


@pytest.mark.parametrize("demo", [True, False], ids=["demo", "full"])
def test_driver_parser_decodes_the_sims_truth(quiet_settings, demo):
    sim = Simulation(quiet_settings, "default", seed=3)
    pilot = Pilot(sim)
    pilot.setup(demo=demo)
    pilot.fly(5.0)
    nav = pilot.fly(2.0, flu=(0.3, -0.4, 0.2, 0.5))
    truth = sim.truth
    assert (DroneState.NAVDATA_DEMO in nav.state) == demo
    assert nav.ctrl_state == CtrlState.FLYING and DroneState.FLYING in nav.state
    if demo:
        assert set(nav.options) == {"demo", "vision_detect"}
    else:
        assert len(nav.options) == 28 and nav.time_s == pytest.approx(sim.time_s, abs=1e-5)
    roll, pitch, yaw = truth.body_rpy_w
    assert nav.flu.roll == pytest.approx(roll, abs=1e-5)
    assert nav.flu.pitch == pytest.approx(pitch, abs=1e-5)
    assert nav.flu.yaw == pytest.approx(yaw, abs=1e-5)
    # Velocity: relative to the surface below (the deck), in the heading frame.
    heading = rot_z(yaw)[:2, :2].T @ (np.array(truth.body_velocity_w[:2]) - np.array(truth.deck_velocity_w[:2]))
    assert (nav.flu.vx, nav.flu.vy) == pytest.approx(tuple(heading), abs=1e-3)
    assert nav.flu.vz == pytest.approx(truth.body_velocity_w[2], abs=1e-3)
    assert nav.flu.altitude == pytest.approx(truth.height_above_surface - sim.sim.flight.rest_height, abs=1.5e-3)
    assert nav.battery_percent == round(truth.battery_percent)
    assert nav.sequence == sim.navdata_sequence
    if not demo:
        # The accelerometer sees the specific force: about 1 g up, in the drone's z-down axes.
        accs = nav.options["phys_measures"].phys_accs
        assert accs[2] == pytest.approx(-1000.0 / math.cos(roll) / math.cos(pitch), rel=0.05)


def test_noise_and_bias_are_there_by_default_and_bounded(settings):
    sim = Simulation(settings, "default", seed=11)
    pilot = Pilot(sim)
    pilot.take_off()
    errors = []
    for _ in range(50):
        nav = pilot.fly(0.1)
        errors.append((nav.flu.roll - sim.truth.body_rpy_w[0], nav.flu.vx - 0.0, nav.flu.altitude - (sim.truth.height_above_surface - 0.05)))
    errors = np.array(errors)
    assert errors.std(axis=0)[0] > 0 and np.abs(errors[:, 0]).max() < math.radians(2.0)
    assert 0.005 < errors.std(axis=0)[1] < 0.1
    assert np.abs(errors[:, 2]).max() < 0.03


def test_packets_carry_checksum_and_landed_state(settings):
    sim = Simulation(settings, "default", seed=1)
    first = parse_navdata(sim.navdata_packet())
    assert DroneState.NAVDATA_BOOTSTRAP in first.state and not first.options
    assert DroneState.COM_WATCHDOG in first.state  # nobody has sent a command yet
    sim.apply_datagram(b'AT*CONFIG=1,"general:navdata_demo","TRUE"\r')
    nav = parse_navdata(sim.navdata_packet())
    assert DroneState.COMMAND_ACK in nav.state and nav.ctrl_state == CtrlState.LANDED
    assert isinstance(nav.demo, DemoOption) and nav.flu.altitude < 0.02
    sim.apply_datagram(b"AT*CTRL=2,5,0\r")
    assert DroneState.COMMAND_ACK not in parse_navdata(sim.navdata_packet()).state


def test_truth_json_round_trips_and_poses_agree(settings):
    from drivers.simulator.truth import GroundTruth, TruthError

    sim = Simulation(settings, "rough", seed=2)
    sim.step(1.0)
    truth = sim.truth
    again = GroundTruth.from_json(truth.to_json())
    assert again == truth
    with pytest.raises(TruthError, match="lacks"):
        GroundTruth.from_json('{"type": "truth"}')
    # body in L and in W describe the same point through the deck pose.
    r_wl = body_to_pad(*truth.deck_rpy_w)
    world = np.array(truth.deck_position_w) + r_wl @ np.array(truth.body_position_l)
    assert world == pytest.approx(np.array(truth.body_position_w), abs=1e-9)
