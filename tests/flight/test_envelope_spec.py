"""The operating envelope as data: strict validation, coverage, seeded draws inside their cells, limits from the physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daemon.cli import main
from daemon.eval.envelope_spec import AXES, ENVELOPE, Capability, EnvelopeError, draw_run, load_envelope, physical_limits, view_at_start
from drivers.simulator.physics import DeckArea, DroneState, FlightModel, Limits, PilotInput
from drivers.simulator.ship import ShipMotion, ShipMotionSpec


@pytest.fixture(scope="module")
def envelope():
    return load_envelope()


def _write(tmp_path, text: str):
    path = tmp_path / "envelope.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_bundled_envelope_covers_every_value_of_every_axis(envelope):
    assert len(envelope.cells) >= 24
    for axis in AXES:
        used = {getattr(c, axis) for c in envelope.cells}
        assert used == set(envelope.values(axis)), axis
    assert set(envelope.starts) == {"low", "thesis", "high", "hidden"}
    assert set(envelope.seas) == {"calm", "moderate", "rough"} and set(envelope.lights) == {"noon", "low-sun", "exposure", "dusk"}
    assert envelope.seas["rough"].heave_amplitude == (0.6, 0.6) and envelope.seas["rough"].roll_amplitude_deg == (6.0, 6.0)
    assert envelope.winds["strong"].speed == (5.0, 6.0) and max(s.turn_rate_deg_s[1] for s in envelope.ships.values()) == 3.0
    # Hard combinations, not one axis at a time only: some cell differs from the calm noon baseline on four axes or more.
    calm = {"sea": "calm", "wind": "light", "ship": "steady", "light": "noon"}
    assert max(sum(getattr(c, a) != v for a, v in calm.items()) for c in envelope.cells) == 4


@pytest.mark.parametrize(
    ("edit", "named"),
    [
        (lambda t: t.replace("heave_amplitude = [0.0, 0.05]", "heave_amplitud = [0.0, 0.05]"), "seas.calm.heave_amplitud"),
        (lambda t: t.replace('sea = "calm"\nwind = "light"\nship = "steady"\nlight = "noon"', 'sea = "clam"\nwind = "light"\nship = "steady"\nlight = "noon"', 1), "cells[0] (low-calm).sea: 'clam'"),
        (lambda t: t.replace("speed = [5.0, 6.0]", "speed = [6.0, 5.0]"), "winds.strong.speed"),
        (lambda t: t.replace('light = "dusk"', 'light = "noon"'), "lights.dusk: no cell uses it"),
        (lambda t: t.replace('name = "thesis-calm"', 'name = "low-calm"'), "cell names must be unique: low-calm"),
        (lambda t: t.replace("max_time_s = 180.0", "max_time_s = -1"), "run.max_time_s"),
        (lambda t: t.replace('view = "pad-whole"', 'view = "somewhere"'), "starts.high.view"),
    ],
)
def test_a_bad_envelope_is_one_error_naming_what_is_wrong(tmp_path, capsys, edit, named):
    text = ENVELOPE.read_text(encoding="utf-8")
    changed = edit(text)
    assert changed != text
    path = _write(tmp_path, changed)
    with pytest.raises(EnvelopeError) as caught:
        load_envelope(path)
    assert named in str(caught.value)
    assert main(["eval", "envelope", "--envelope", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("helideck: error: ") and named in err and "\n" not in err and "Traceback" not in err


def test_not_toml_and_missing_files_are_one_line_errors(tmp_path):
    with pytest.raises(EnvelopeError, match="not valid TOML"):
        load_envelope(_write(tmp_path, "cells = [\n"))
    with pytest.raises(EnvelopeError, match="cannot read envelope"):
        load_envelope(tmp_path / "nope.toml")


def test_every_run_draws_inside_its_cell_and_the_same_seed_draws_the_same_run(envelope, settings):
    for cell in envelope.cells:
        start, ship, wind = envelope.starts[cell.start], envelope.ships[cell.ship], envelope.winds[cell.wind]
        sea, light = envelope.seas[cell.sea], envelope.lights[cell.light]
        draws = [draw_run(envelope, cell, seed, settings) for seed in (1, 2, 3)]
        assert draw_run(envelope, cell, 2, settings) == draws[1]
        assert draws[0].parameters != draws[1].parameters
        for draw in draws:
            sc = draw.scenario
            x, y, z = sc.start.position
            if start.position is None:
                assert start.height[0] <= z <= start.height[1] and start.distance[0] - 1e-9 <= math.hypot(x, y) <= start.distance[1] + 1e-9
            assert start.yaw_deg[0] <= sc.start.yaw_deg <= start.yaw_deg[1]
            if start.view != "any":
                assert view_at_start(sc, settings) == start.view, (cell.name, draw.seed)
            assert ship.speed[0] <= sc.ship.surge_speed <= ship.speed[1]
            assert ship.turn_rate_deg_s[0] <= abs(sc.ship.turn_rate_deg_s) <= ship.turn_rate_deg_s[1]
            assert wind.speed[0] <= sc.wind.speed <= wind.speed[1] and wind.gust_std[0] <= sc.wind.gust_std <= wind.gust_std[1]
            assert sea.heave_amplitude[0] <= sc.ship.heave_amplitude <= sea.heave_amplitude[1]
            assert sea.heave_period_s[0] <= sc.ship.heave_period_s <= sea.heave_period_s[1]
            assert light.sun_elevation_deg[0] <= sc.lighting.sun_elevation_deg <= light.sun_elevation_deg[1]
            assert light.noise_sigma[0] <= sc.camera.noise_sigma <= light.noise_sigma[1]


def test_a_start_that_cannot_meet_its_view_fails_naming_the_cell(tmp_path, settings):
    text = ENVELOPE.read_text(encoding="utf-8").replace("height = [5.0, 10.0]\ndistance = [0.0, 8.0]", "height = [5.0, 10.0]\ndistance = [30.0, 40.0]")
    envelope = load_envelope(_write(tmp_path, text))
    with pytest.raises(EnvelopeError, match="cell high-calm: start 'high' cannot meet its view 'pad-whole'"):
        draw_run(envelope, envelope.cell("high-calm"), 1, settings)


def test_the_top_airspeed_is_what_the_simulated_airframe_reaches(settings):
    """The limit is the physics' own: full tilt in still air settles at g·tan(tilt)/drag in the flight model."""
    can = Capability.of(settings)
    model = FlightModel(settings.sim.flight, DeckArea((0.0, 0.0), 7.0, 4.5))
    ship = ShipMotion(ShipMotionSpec())
    state = DroneState(position=np.zeros(3), velocity=np.zeros(3))
    model.place_flying(state, np.array([0.0, 0.0, 5.0]), 0.0, ship.pose(0.0))
    drone = settings.driver.drone_config
    limits = Limits(drone.euler_angle_max, drone.vz_max, drone.yaw_rate_max, drone.altitude_max)
    full_ahead = PilotInput(True, 0.0, settings.control.autonomous.max_horizontal, 0.0, 0.0)
    dt = settings.sim.flight.physics_dt_s
    for i in range(int(20.0 / dt)):  # 20 s ≫ the 1/drag = 2 s time constant
        model.step(state, full_ahead, True, limits, np.zeros(3), ship.pose(i * dt), dt)
    assert float(np.hypot(*state.velocity[:2])) == pytest.approx(can.top_airspeed, rel=0.02)


def test_cells_outside_the_envelope_follow_from_the_configured_tilt_and_drag(envelope, settings):
    reasons = {c.name: physical_limits(envelope, c, settings) for c in envelope.cells}
    assert not reasons["thesis-calm"] and not reasons["hidden-moderate-turning"]
    assert any(reasons.values()) and not all(reasons.values())

    def tilted(degrees: float):
        return settings.model_copy(update={"driver": settings.driver.model_copy(update={"drone_config": settings.driver.drone_config.model_copy(update={"euler_angle_max_deg": degrees})})})

    indoor, outdoor = tilted(12.0), tilted(25.0)  # the SDK's indoor default, and what a drone needs over a ship
    assert "exceeds the top airspeed 4.2 m/s at 12.0° tilt" in physical_limits(envelope, envelope.cell("thesis-strong-wind"), indoor)[0]
    assert not physical_limits(envelope, envelope.cell("thesis-moderate-wind"), outdoor)  # 6 m/s apparent < 9.2 m/s at 25°
    assert physical_limits(envelope, envelope.cell("thesis-rough-storm"), outdoor)  # 10.5 m/s apparent: still too much
    draggier = settings.model_copy(update={"sim": settings.sim.model_copy(update={"flight": settings.sim.flight.model_copy(update={"drag_per_s": 2.0})})})
    assert physical_limits(envelope, envelope.cell("thesis-calm"), draggier)  # top airspeed a quarter: 2.3 m/s at 25°
    slow_climb = settings.model_copy(update={"driver": settings.driver.model_copy(update={"drone_config": settings.driver.drone_config.model_copy(update={"control_vz_max_mm_s": 300.0})})})
    assert any("heaves" in r for r in physical_limits(envelope, envelope.cell("thesis-rough-sea"), slow_climb))

