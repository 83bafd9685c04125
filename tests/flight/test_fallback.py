"""FALLBACK and ABORT are bounded: hold over the pad estimate, search about it when unsure, land on the PID after the
timeout (onto the pad when sure of it, before the timeout when centred over it).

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
    # Too unsure of the pad to come down onto it: a guided descent where the drone is, on the PID (the drone's own
    # landing from 2 m drifts in a gust), and the land command at the touchdown height.
    assert planner.phase is Phase.ABORT and g.kind is GuidanceKind.SETPOINT and g.setpoint.velocity[2] < 0
    assert "guided descent where we are" in planner.transitions[-1].reason
    t, g = run(planner, drone, 10.0, t0=t, until=lambda p, g: g.kind is GuidanceKind.LAND)
    assert g.kind is GuidanceKind.LAND and drone.position[2] <= settings.landing.touchdown_height + 0.02
    assert math.hypot(*drone.position[:2]) < 0.05 and "land command (down at" in planner.transitions[-1].reason
    assert run(planner, drone, 0.5, t0=t)[1].kind is GuidanceKind.LAND  # and it stays landing


def test_fallback_centred_over_a_sure_estimate_lands_on_the_pad_without_waiting_out_the_timeout(settings):
    s = settings.landing
    planner = _fallback_planner(settings, fallback_timeout_s=60.0)
    drone = Fake([1.5, -1.0, 3.0], std=0.05, drift=0.0)
    t, _ = run(planner, drone, 0.1)
    planner.enter(t, Phase.FALLBACK, "3 go-arounds used up")  # as the gusts of a rough sea leave it
    t, g = run(planner, drone, 20.0, t0=t, until=lambda p, g: p.phase is not Phase.FALLBACK)
    assert planner.phase is Phase.ABORT and t < 15.0  # long before the 60 s timeout
    assert "centred over a sure pad estimate" in planner.transitions[-1].reason and "onto the pad" in planner.transitions[-1].reason
    drone.position[:2] = [1.0, 0.0]  # a gust: the descent holds its height until back over the pad
    _, g = run(planner, drone, 0.1, t0=t, follow=False)
    assert g.setpoint.position[:2] == (0.0, 0.0) and g.setpoint.velocity[2] == 0.0 and drone.position[2] > s.touchdown_height
    t, g = run(planner, drone, 20.0, t0=t, until=lambda p, g: g.kind is GuidanceKind.LAND)
    assert g.kind is GuidanceKind.LAND and math.hypot(*drone.position[:2]) < 0.02


def test_abort_unsure_over_the_water_searches_about_the_estimate_and_lands_at_it_after_the_bound(settings):
    s = settings.landing
    planner = _fallback_planner(settings, fallback_timeout_s=1.0)
    drone = Fake([0.5, 0.0, 3.0], std=2.0, drift=0.0)  # long lost: dead reckoning's std, probably over the water
    drone.vision = False
    drone.last_fix = -30.0
    drone.over_deck = 0.2
    t, g = run(planner, drone, 3.0, until=lambda p, g: p.phase is Phase.ABORT)
    assert planner.phase is Phase.ABORT and "bounded search about the pad estimate" in planner.transitions[-1].reason
    entered = t
    t, g = run(planner, drone, s.abort_to_deck_timeout_s - 1.0, t0=t)
    radius = math.hypot(*g.setpoint.position[:2])
    assert planner.phase is Phase.ABORT and g.kind is GuidanceKind.SETPOINT and 0.0 < radius <= s.search_max_radius + 1e-6
    t, g = run(planner, drone, 2.0, t0=t, until=lambda p, g: g.setpoint is not None and g.setpoint.velocity[2] < 0)
    assert t - entered == pytest.approx(s.abort_to_deck_timeout_s, abs=0.1)
    assert "probability 0.20 after" in planner.transitions[-1].reason
    t, g = run(planner, drone, 60.0, t0=t, until=lambda p, g: g.kind is GuidanceKind.LAND)
    assert g.kind is GuidanceKind.LAND  # bounded: never a hover until the battery is empty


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
        assert phases[-1] in ("ABORT", "LANDED") and any("guided descent" in tr["reason"] for tr in result.transitions)
    assert np.isfinite(result.touchdown_error_m) and result.touchdown_error_m < 1.5
