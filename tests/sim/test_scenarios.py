"""Scenario files: every bundled one loads and starts where it says; bad ones are named errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.simulator.scenario import ScenarioError, bundled_scenarios, load_scenario, parse_scenario
from drivers.simulator.simulation import Simulation
from tests.sim.pilot import Pilot


def test_bundled_scenarios_load():
    names = bundled_scenarios()
    assert {"default", "wind", "rough", "thesis-landing"} <= set(names)
    for name in names:
        assert load_scenario(name).name == name


def test_thesis_landing_starts_hovering_at_the_thesis_point(settings):
    sim = Simulation(settings, "thesis-landing", seed=1)
    truth = sim.truth
    assert truth.body_position_l == pytest.approx((1.0, 2.0, 3.5))
    assert truth.body_rpy_l[2] == pytest.approx(math.radians(-90.0))
    assert truth.ctrl_state == "HOVERING"
    pilot = Pilot(sim)
    pilot.setup()
    pilot.fly(10.0)
    assert np.array(sim.truth.body_position_l) == pytest.approx((1.0, 2.0, 3.5), abs=0.05)  # altitude_max raised


def test_default_scenario_sits_on_the_pad(settings):
    sim = Simulation(settings, "default", seed=1)
    assert sim.truth.ctrl_state == "LANDED"
    assert sim.truth.body_position_l[:2] == pytest.approx((0.0, 0.0))


@pytest.mark.parametrize(
    "data, key",
    [
        ({"name": "x", "ship": {"heave_amplitud": 1.0}}, "ship.heave_amplitud"),
        ({"name": "x", "wind": {"speed": -1.0}}, "wind.speed"),
        ({"name": "x", "start": {"position": [50.0, 0.0, 0.0]}}, "on the deck"),
        ({"name": "x", "events": [{"kind": "occlusion", "start_s": 1.0, "duration_s": 1.0}]}, "polygon"),
        ({"name": "x", "events": [{"kind": "meteor", "start_s": 1.0, "duration_s": 1.0}]}, "events.0.kind"),
        ({"ship": {}}, "name"),
    ],
)
def test_bad_scenarios_name_the_key(data, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        parse_scenario(data, "bad.toml")


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read scenario"):
        load_scenario(tmp_path / "nope.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(broken)


def test_scripted_events_drop_video_and_navdata_and_occlude_the_pad(settings):
    sim = Simulation(settings, "dropouts", seed=1)
    sim.apply_datagram(b'AT*CONFIG=1,"video:video_channel","1"\r')
    sim.step(3.0)
    assert not sim.video_lost and not sim.navdata_lost
    clear = sim.render_frame()
    sim.step(1.5)
    assert sim.video_lost
    sim.step(3.5)
    assert sim.navdata_lost and not sim.video_lost
    sim.step(4.0)
    covered = sim.render_frame()
    hsv_clear = np.count_nonzero((clear[..., 1] > 90) & (clear[..., 0] < 20))  # green pad pixels (B low, G high)
    hsv_cover = np.count_nonzero((covered[..., 1] > 90) & (covered[..., 0] < 20))
    assert hsv_cover < 0.7 * hsv_clear


def test_front_camera_until_the_bottom_one_is_chosen(settings):
    sim = Simulation(settings, "thesis-landing", seed=1)
    front = sim.render_frame()
    sky, sea = front[:40].mean(axis=(0, 1)), front[-40:].mean(axis=(0, 1))
    assert sky[0] > 180 and sea[0] < 140  # bright sky above a darker sea: the horizon, as the front camera sees it
    sim.apply_datagram(b'AT*CONFIG=1,"video:video_channel","1"\r')
    bottom = sim.render_frame()
    assert bottom.shape == front.shape and not np.array_equal(bottom[:40], front[:40])


def test_bad_drone_config_in_a_scenario_is_named(settings):
    scenario = parse_scenario({"name": "x", "drone_config": {"control:euler_angle_max": "2.5"}})
    with pytest.raises(ScenarioError, match=r"drone_config\.control:euler_angle_max"):
        Simulation(settings, scenario, seed=1)
