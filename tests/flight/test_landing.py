"""Every transition of the autonomous landing state machine, each abort reason included."""

from __future__ import annotations

import math

import numpy as np

from daemon.control.guidance import GuidanceKind
from daemon.control.landing import AutonomousLanding, LandingInputs, Phase
from estimation.fused import EstimateSource, FusedEstimate

DT = 1 / 30


class Fake:
    """A perfect follower with a steady stream of fresh fixes (age cycling like a 15 Hz camera)."""

    def __init__(self, position, std=0.01):
        self.position = np.array(position, dtype=float)
        self.std = std
        self.heave_rate = 0.0
        self.vision = True
        self.last_fix = 0.0

    def estimate(self, t):
        if self.vision and t - self.last_fix >= 1 / 15 - 1e-9:
            self.last_fix = t
        source = EstimateSource.VISION if t - self.last_fix < 0.5 else EstimateSource.DEAD_RECKONING
        cov = np.eye(7) * self.std**2
        return FusedEstimate(t, self.position.copy(), np.zeros(3), 0.0, cov, source, t - self.last_fix, deck_heave_rate=self.heave_rate)


def run(planner, drone, seconds, t0=0.0, follow=True, inputs=LandingInputs(), until=None):
    t = t0
    g = None
    while t < t0 + seconds:
        g = planner.step(t, drone.estimate(t), inputs)
        if follow and g.kind is GuidanceKind.SETPOINT:
            target = np.array(g.setpoint.position)
            delta = target - drone.position
            n = np.linalg.norm(delta)
            drone.position += delta if n < 0.8 * DT else delta / n * 0.8 * DT  # flies at most 0.8 m/s
        t += DT
        if until is not None and until(planner, g):
            break
    return t, g


def phases(planner):
    return [tr.to_state for tr in planner.transitions]


def test_nominal_landing_goes_through_every_phase(settings):
    planner = AutonomousLanding(settings.landing)
    drone = Fake([1.0, 2.0, 3.5])
    t, g = run(planner, drone, 60, until=lambda p, g: g.kind is GuidanceKind.LAND)
    assert g.kind is GuidanceKind.LAND
    assert phases(planner)[:5] == ["HORIZONTAL_APPROACH", "DESCEND", "FINAL", "FINAL", "FINAL"]
    assert "commit" in planner.transitions[-2].reason
    # The committed descent is flown on the PID down to the touchdown height, then land.
    assert "touchdown" in planner.transitions[-1].reason
    assert drone.position[2] <= settings.landing.touchdown_height + 1e-6
    assert math.hypot(*drone.position[:2]) < settings.landing.final_radius
    t, g = run(planner, drone, 0.5, t0=t, inputs=LandingInputs(landed=True))
    assert planner.phase is Phase.LANDED and g.kind is GuidanceKind.LAND


def test_search_when_pad_not_in_view_then_acquire(settings):
    planner = AutonomousLanding(settings.landing)
    drone = Fake([0.5, 0.5, 2.0])
    drone.vision = False
    drone.last_fix = -10.0
    run(planner, drone, 3.0)
    assert planner.phase is Phase.SEARCH
    assert drone.position[2] > 2.5  # climbing to the search height
    drone.vision = True
    run(planner, drone, 1.0, t0=3.0)
    assert planner.phase is Phase.HORIZONTAL_APPROACH
    assert "acquired" in planner.transitions[-1].reason


def test_descend_only_while_centred(settings):
    planner = AutonomousLanding(settings.landing)
    drone = Fake([0.0, 0.0, 2.0])
    t, _ = run(planner, drone, 3.0, until=lambda p, g: p.phase is Phase.DESCEND)
    assert planner.phase is Phase.DESCEND
    run(planner, drone, 1.0, t0=t)
    z_before = drone.position[2]
    # A gust pushes the drone off-centre; the planner holds height, the follower is disabled so it stays there.
    drone.position[:2] = [0.6, 0.0]
    t, g = run(planner, drone, 2.0, t0=t + 1.0, follow=False)
    assert planner.phase is Phase.DESCEND
    assert g.setpoint.position[2] >= z_before - 0.36  # at most the 0.5 s look-ahead, not 2 s of descent
    assert g.setpoint.position[:2] == (0.0, 0.0)


def _descending(settings):
    planner = AutonomousLanding(settings.landing)
    drone = Fake([0.0, 0.0, 2.0])
    t, _ = run(planner, drone, 10.0, until=lambda p, g: p.phase is Phase.DESCEND)
    t, _ = run(planner, drone, 1.0, t0=t)
    return planner, drone, t


def test_target_lost_during_descent_goes_around_never_lands(settings):
    planner, drone, t = _descending(settings)
    drone.vision = False
    t, g = run(planner, drone, 3.0, t0=t)
    assert "GO_AROUND" in phases(planner)
    reason = next(tr.reason for tr in planner.transitions if tr.to_state == "GO_AROUND")
    assert "target lost" in reason
    assert all(tr.to_state != "LANDED" for tr in planner.transitions) and not planner.committed
    assert g.kind is not GuidanceKind.LAND


def test_covariance_too_large_goes_around(settings):
    planner, drone, t = _descending(settings)
    drone.std = 0.5
    run(planner, drone, 0.2, t0=t)
    reason = next(tr.reason for tr in planner.transitions if tr.to_state == "GO_AROUND")
    assert "std" in reason


def test_outside_cone_goes_around(settings):
    planner, drone, t = _descending(settings)
    drone.position[:2] = [2.5, 0.0]
    run(planner, drone, 0.1, t0=t, follow=False)
    reason = next(tr.reason for tr in planner.transitions if tr.to_state == "GO_AROUND")
    assert "cone" in reason


def test_go_around_climbs_then_approaches_again(settings):
    planner, drone, t = _descending(settings)
    z = drone.position[2]
    drone.position[:2] = [2.5, 0.0]
    t, _ = run(planner, drone, 0.1, t0=t, follow=False)
    t, _ = run(planner, drone, 10.0, t0=t, until=lambda p, g: p.phase is Phase.HORIZONTAL_APPROACH)
    assert planner.phase is Phase.HORIZONTAL_APPROACH
    assert drone.position[2] >= max(z + settings.landing.go_around_climb, settings.landing.approach_height) - 0.2


def test_too_many_go_arounds_fall_back_to_a_safe_hold(settings):
    planner, drone, t = _descending(settings)
    for _ in range(settings.landing.max_go_arounds + 1):
        t, _ = run(planner, drone, 30.0, t0=t, until=lambda p, g: p.phase is Phase.DESCEND)
        drone.position[:2] = [6.0, 0.0]  # far outside the cone, whatever the height
        t, g = run(planner, drone, 0.1, t0=t, follow=False)
    assert planner.phase is Phase.FALLBACK
    assert "go-arounds used up" in planner.transitions[-1].reason
    t, g = run(planner, drone, 2.0, t0=t)
    assert g.kind is GuidanceKind.SETPOINT and g.setpoint.position[2] >= settings.landing.approach_height


def test_battery_low_aborts_and_lands_here(settings):
    planner, drone, t = _descending(settings)
    _, g = run(planner, drone, 0.1, t0=t, inputs=LandingInputs(battery_percent=5.0))
    assert planner.phase is Phase.ABORT and g.kind is GuidanceKind.LAND
    assert "battery" in planner.transitions[-1].reason


def test_final_waits_for_a_calm_deck(settings):
    planner = AutonomousLanding(settings.landing)
    drone = Fake([0.0, 0.0, 1.0])
    drone.heave_rate = 0.3  # deck moving fast
    t, g = run(planner, drone, 20.0, until=lambda p, g: p.phase is Phase.FINAL)
    t, g = run(planner, drone, 2.0, t0=t)
    assert not planner.committed
    drone.heave_rate = 0.02  # near the crest
    t, g = run(planner, drone, 0.2, t0=t)
    assert planner.committed and g.kind is GuidanceKind.SETPOINT and g.setpoint.velocity[2] < 0
    assert "deck calm" in planner.transitions[-1].reason


def test_search_timeout_falls_back(settings):
    planner = AutonomousLanding(settings.landing.model_copy(update={"search_timeout_s": 2.0}))
    drone = Fake([0.0, 0.0, 2.0])
    drone.vision = False
    drone.last_fix = -10.0
    run(planner, drone, 3.0)
    assert planner.phase is Phase.FALLBACK and "not found" in planner.transitions[-1].reason


def test_operator_abort_is_logged(settings):
    planner, drone, t = _descending(settings)
    planner.abort(t, "operator abort")
    assert planner.phase is Phase.ABORT and planner.transitions[-1].reason == "operator abort"
    assert planner.step(t + 0.1, drone.estimate(t + 0.1)).kind is GuidanceKind.HOVER
