"""FALLBACK is bounded: hold over the pad estimate, search about it when unsure, land where we are after the timeout.

The lock-step run reproduces the field report: vision starved (each frame
takes 0.75 s, so ~1.3 fixes/s arrive ~0.85 s late), the landing falls back,
and the drone must neither wander off the ship nor hover forever.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from daemon.control.guidance import GuidanceKind
from daemon.control.landing import AutonomousLanding, LandingInputs, Phase
from daemon.eval.landing import SCENARIO, landing_scenario, run_once
from drivers.simulator.scenario import load_scenario
from tests.flight.test_landing import Fake, landing_planner, run


def _fallback_planner(settings, **update):
    return landing_planner(settings, search_timeout_s=1.0, **update)


def test_fallback_flies_back_over_the_pad_and_lands_after_the_timeout(settings):
    planner = _fallback_planner(settings, fallback_timeout_s=10.0)
    # The EKF bridging with a steady std, too wide to fly an approach on at 1.5 m (0.375 m), sure enough to hold on.
    drone = Fake([1.5, -1.0, 1.5], std=0.45, drift=0.0)
    drone.vision = False  # the estimate is there, no fresh fixes: search times out
    drone.last_fix = -5.0
    t, g = run(planner, drone, 1.5)
    assert planner.phase is Phase.FALLBACK and "holding over the pad estimate" in planner.transitions[-1].reason
    assert planner.max_std(1.5, approach=True) < drone.std < settings.landing.fallback_max_std
    t, g = run(planner, drone, 7.0, t0=t)
    assert g.kind is GuidanceKind.SETPOINT and math.hypot(*drone.position[:2]) < 0.05  # back over the pad, not where it fell back
    assert settings.landing.approach_height - 0.05 <= drone.position[2] <= settings.landing.search_height + 0.05
    t, g = run(planner, drone, 3.0, t0=t, until=lambda p, g: p.phase is not Phase.FALLBACK)
    assert planner.phase is Phase.ABORT and g.kind is GuidanceKind.LAND
    assert "landing where we are" in planner.transitions[-1].reason
    assert run(planner, drone, 0.5, t0=t)[1].kind is GuidanceKind.LAND  # and it stays landing


def test_fallback_with_an_unsure_estimate_searches_a_bounded_spiral(settings):
    planner = _fallback_planner(settings, fallback_timeout_s=60.0)
    drone = Fake([0.5, 0.0, 3.0], std=2.0, drift=0.0)  # dead reckoning long past any fix (its std set by hand)
    drone.vision = False
    drone.last_fix = -30.0
    t, _ = run(planner, drone, 1.5)
    assert planner.phase is Phase.FALLBACK and "bounded search" in planner.transitions[-1].reason
    radii = []
    for _ in range(40):
        t, g = run(planner, drone, 1.0, t0=t)
        radii.append(math.hypot(*g.setpoint.position[:2]))
    assert max(radii) <= settings.landing.search_max_radius + 1e-6 and max(radii) > 1.0
    drone.std = 0.05  # the pad back in view: hold over it again, logged once
    run(planner, drone, 0.5, t0=t)
    notes = [tr.reason for tr in planner.transitions if tr.from_state == tr.to_state == "FALLBACK"]
    assert notes == ["holding over the pad estimate (std 0.05 m)"]


def test_fallback_without_any_estimate_hovers_then_lands(settings):
    planner = _fallback_planner(settings, fallback_timeout_s=2.0)
    t = 0.0
    while t < 1.2:
        g = planner.step(t, None, LandingInputs())
        t += 1 / 30
    assert planner.phase is Phase.FALLBACK and g.kind is GuidanceKind.HOVER
    while t < 3.5:
        g = planner.step(t, None, LandingInputs())
        t += 1 / 30
    assert planner.phase is Phase.ABORT and g.kind is GuidanceKind.LAND


@pytest.mark.timeout(180)
def test_starved_vision_landing_stays_over_the_ship_and_ends_landed(settings):
    quick = settings.model_copy(update={"landing": settings.landing.model_copy(update={"search_timeout_s": 10.0, "fallback_timeout_s": 8.0})})
    result = run_once(quick, landing_scenario(load_scenario(SCENARIO), 1), seed=1, vision_delay_s=0.75, max_time_s=40.0)
    phases = [tr["to"] for tr in result.transitions if tr["kind"] == "planner"]
    assert result.vision_frames < 60  # starved: ~1.3 frames/s processed
    assert result.landed and result.surface == "deck", (phases, result.max_offset_m)
    assert result.max_offset_m < 3.0  # never further than this from the pad (ground truth)
    if "FALLBACK" in phases:
        assert phases[-1] in ("ABORT", "LANDED") and any("landing where we are" in tr["reason"] for tr in result.transitions)
    assert np.isfinite(result.touchdown_error_m) and result.touchdown_error_m < 1.5
