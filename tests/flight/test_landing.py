"""Every transition of the autonomous landing state machine, each abort reason included."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daemon.control.guidance import GuidanceKind
from daemon.control.landing import AutonomousLanding, LandingInputs, Phase
from estimation.fused import EstimateSource, FusedEstimate

DT = 1 / 30


def landing_planner(settings, **update) -> AutonomousLanding:
    """The autonomous planner of ``config.toml``'s [landing] (with ``update`` applied)."""
    return AutonomousLanding(settings.landing.model_copy(update=update))


class Fake:
    """A perfect follower with a steady stream of fresh fixes (age cycling like a 15 Hz camera); without fixes
    its std grows like dead reckoning's, ``drift`` m per second of the pad out of view."""

    def __init__(self, position, std=0.01, drift=0.05):
        self.position = np.array(position, dtype=float)
        self.std = std
        self.drift = drift
        self.heave = 0.0
        self.heave_rate = 0.0
        self.heave_period = 8.0
        self.over_deck = 1.0
        self.vision = True
        self.last_fix = 0.0

    def estimate(self, t):
        if self.vision and t - self.last_fix >= 1 / 15 - 1e-9:
            self.last_fix = t
        source = EstimateSource.VISION if t - self.last_fix < 0.5 else EstimateSource.DEAD_RECKONING
        cov = np.eye(7) * (self.std + self.drift * max(0.0, t - self.last_fix - 1 / 15)) ** 2
        return FusedEstimate(
            t, self.position.copy(), np.zeros(3), 0.0, cov, source, t - self.last_fix, deck_heave=self.heave, deck_heave_rate=self.heave_rate,
            deck_heave_period_s=self.heave_period, over_deck=self.over_deck
        )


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
    planner = landing_planner(settings)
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
    planner = landing_planner(settings)
    drone = Fake([0.5, 0.5, 2.0])
    drone.vision = False
    drone.last_fix = -10.0
    _, g = run(planner, drone, 3.0)
    assert planner.phase is Phase.SEARCH and g.look  # where the camera should look, not where the body should be
    assert drone.position[2] > 2.5  # climbing to the search height
    drone.vision = True
    run(planner, drone, 1.0, t0=3.0)
    assert planner.phase is Phase.HORIZONTAL_APPROACH
    assert "acquired" in planner.transitions[-1].reason


def test_descend_only_while_centred(settings):
    planner = landing_planner(settings)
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
    planner = landing_planner(settings)
    drone = Fake([0.0, 0.0, 2.0])
    t, _ = run(planner, drone, 10.0, until=lambda p, g: p.phase is Phase.DESCEND)
    t, _ = run(planner, drone, 1.0, t0=t)
    return planner, drone, t


def test_a_short_loss_is_ridden_out_on_the_prediction(settings):
    planner, drone, t = _descending(settings)
    z = drone.position[2]
    drone.vision = False
    t, g = run(planner, drone, 1.0, t0=t)  # std 0.01 + 0.05/s: well inside max_horizontal_std
    assert planner.phase is Phase.DESCEND and "GO_AROUND" not in phases(planner)
    assert drone.position[2] < z - 0.2  # still descending on the prediction
    drone.vision = True
    run(planner, drone, 0.5, t0=t)
    assert planner.phase is Phase.DESCEND


def test_target_lost_during_descent_goes_around_when_the_std_allows_no_more_never_lands(settings):
    planner, drone, t = _descending(settings)
    drone.vision = False
    t, g = run(planner, drone, 4.0, t0=t)
    assert "GO_AROUND" in phases(planner)
    reason = next(tr.reason for tr in planner.transitions if tr.to_state == "GO_AROUND")
    assert "estimate std" in reason and "pad out of view" in reason
    s = settings.landing  # the tolerated std widens with height, as the view and the acceptance radius do
    assert planner.max_std(0.0) == s.max_horizontal_std and planner.max_std(8.0) == pytest.approx(s.max_horizontal_std + 8.0 * s.max_horizontal_std_per_m)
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


def test_battery_low_aborts_and_lands_on_a_guided_descent(settings):
    planner, drone, t = _descending(settings)
    t, g = run(planner, drone, 0.1, t0=t, inputs=LandingInputs(battery_percent=5.0))
    assert planner.phase is Phase.ABORT and g.kind is GuidanceKind.SETPOINT and g.setpoint.velocity[2] < 0
    assert "battery" in planner.transitions[-1].reason and "guided descent onto the pad" in planner.transitions[-1].reason
    t0, descent = t, drone.position[2] / settings.landing.descent_speed
    t, g = run(planner, drone, descent + settings.landing.abort_descent_slack_s, t0=t, inputs=LandingInputs(battery_percent=5.0), until=lambda p, g: g.kind is GuidanceKind.LAND)
    assert g.kind is GuidanceKind.LAND and t - t0 < descent + 2.0 and drone.position[2] <= settings.landing.touchdown_height + 0.02


def test_final_waits_for_a_calm_deck(settings):
    planner = landing_planner(settings)
    drone = Fake([0.0, 0.0, 1.0])
    drone.heave_rate = 0.45  # deck moving fast (and still at contact)
    t, g = run(planner, drone, 20.0, until=lambda p, g: p.phase is Phase.FINAL)
    t, g = run(planner, drone, 2.0, t0=t)
    assert not planner.committed
    drone.heave_rate = 0.02  # near the crest
    t, g = run(planner, drone, 0.2, t0=t)
    assert planner.committed and g.kind is GuidanceKind.SETPOINT and g.setpoint.velocity[2] < 0
    assert "deck calm" in planner.transitions[-1].reason


def test_final_commits_for_a_calm_deck_at_contact_not_now(settings):
    """FINAL holds over the swell's crest and times the commit so the deck is calm when the drone meets it."""
    s = settings.landing
    amp, w = 0.6, 2 * math.pi / 8.0
    final_z = s.final_height + amp  # over the deck's mean level
    planner = landing_planner(settings)
    drone = Fake([0.0, 0.0, 1.0])

    def swell(phase):
        drone.heave, drone.heave_rate = amp * math.sin(phase), amp * w * math.cos(phase)
        drone.position[2] = final_z - drone.heave  # the drone holds still over the mean level

    swell(math.pi / 2)  # at the crest now: falling away, and rising fast again by the time they meet
    t, g = run(planner, drone, 20.0, until=lambda p, g: p.phase is Phase.FINAL)
    assert g.setpoint.position[2] == pytest.approx(s.final_height, abs=0.01)  # over the crest
    t, g = run(planner, drone, 1.0, t0=t, follow=False)
    assert not planner.committed
    # The crest arrives just as the drone, sinking from final_z, reaches the touchdown height over it: rising fast now.
    swell(math.pi / 2 - w * (final_z - amp - s.touchdown_height) / s.final_descent_speed)
    assert drone.heave_rate > s.heave_rate_max
    t, g = run(planner, drone, 0.05, t0=t, follow=False)
    assert planner.committed and "deck calm at contact" in planner.transitions[-1].reason


def test_a_committed_descent_that_drifts_off_centre_goes_back_up_to_centre_again(settings):
    planner = landing_planner(settings)
    drone = Fake([0.0, 0.0, 1.0])
    t, g = run(planner, drone, 30.0, until=lambda p, g: p.committed)
    assert planner.committed
    drone.position[:2] = [settings.landing.recentre_radius + 0.02, 0.0]  # a gust, still well above the deck
    t, g = run(planner, drone, 0.1, t0=t, follow=False)
    assert not planner.committed and "re-centring" in planner.transitions[-1].reason
    assert g.setpoint.position == (0.0, 0.0, settings.landing.final_height)
    t, g = run(planner, drone, 30.0, t0=t, until=lambda p, g: g.kind is GuidanceKind.LAND)
    assert g.kind is GuidanceKind.LAND and math.hypot(*drone.position[:2]) < settings.landing.final_radius


def test_each_re_centre_widens_the_limit_so_gusts_cannot_cycle_the_descent_for_ever(settings):
    s = settings.landing
    planner = landing_planner(settings)
    drone = Fake([0.0, 0.0, 1.0])
    drift = s.recentre_radius + s.recentre_radius_growth / 2  # every gust pushes this far: beyond the first limit only
    t, g = run(planner, drone, 30.0, until=lambda p, g: p.committed)
    drone.position[:2] = [drift, 0.0]
    t, g = run(planner, drone, 0.1, t0=t, follow=False)
    assert not planner.committed and "re-centring" in planner.transitions[-1].reason
    t, g = run(planner, drone, 30.0, t0=t, until=lambda p, g: p.committed)
    drone.position[:2] = [drift, 0.0]  # the same gust again: within the widened limit, the descent goes on
    t, g = run(planner, drone, 0.1, t0=t, follow=False)
    assert planner.committed
    limits = [planner.touchdown.recentre_limit]
    while len(limits) < 10:  # ever stronger gusts: each goes just past the limit, which stops at recentre_radius_max
        drone.position[:2] = [limits[-1] + 0.005, 0.0]
        t, g = run(planner, drone, 0.1, t0=t, follow=False)
        assert not planner.committed
        t, g = run(planner, drone, 30.0, t0=t, until=lambda p, g: p.committed)
        limits.append(planner.touchdown.recentre_limit)
    assert limits == sorted(limits) and limits[-1] == pytest.approx(s.recentre_radius_max) and limits[0] < limits[-1]


def test_a_committed_descent_lands_when_the_deck_meets_it_and_goes_back_up_when_the_deck_gets_away(settings):
    s = settings.landing
    planner = landing_planner(settings)
    drone = Fake([0.0, 0.0, 1.0])
    t, g = run(planner, drone, 30.0, until=lambda p, g: p.committed)
    drone.position[:2] = [s.touchdown_radius + 0.01, 0.0]  # not centred enough to land by choice...
    drone.position[2] = s.touchdown_contact_height - 0.01  # ...but the deck has come up against the drone
    _, g = run(planner, drone, 0.05, t0=t, follow=False)
    assert g.kind is GuidanceKind.LAND and "on the deck" in planner.transitions[-1].reason

    planner = landing_planner(settings)
    drone = Fake([0.0, 0.0, 1.0])
    t, g = run(planner, drone, 30.0, until=lambda p, g: p.committed)
    t_commit = t
    while planner.committed:  # the deck falls away faster than the committed descent sinks
        drone.heave_rate = -2.0 * s.final_descent_speed
        drone.heave += drone.heave_rate * DT
        g = planner.step(t, drone.estimate(t), LandingInputs())
        t += DT
    assert t - t_commit == pytest.approx(s.final_descent_timeout_s, abs=2 * DT)
    assert "the deck got away" in planner.transitions[-1].reason and g.kind is GuidanceKind.SETPOINT  # back up, to commit again


def test_after_its_budget_in_final_a_commit_is_the_last_and_lands(settings):
    """Gusts and a swell that un-commit every descent (the deck getting away each time) once held a drone over the
    pad until the run's time was up: after ``final_budget_s`` in FINAL the next commit no longer goes back up (here
    the drone never gets down, so it lands as it is after ``last_commit_timeout_s``)."""
    s = settings.landing
    planner = landing_planner(settings, final_budget_s=20.0)
    drone = Fake([0.0, 0.0, 1.0])
    t, _ = run(planner, drone, 30.0, until=lambda p, g: p.phase is Phase.FINAL)
    entered, g, uncommits = t, None, 0
    while t - entered < 60.0 and (g is None or g.kind is not GuidanceKind.LAND):
        was = planner.committed
        g = planner.step(t, drone.estimate(t), LandingInputs())
        uncommits += was and not planner.committed
        if g.kind is GuidanceKind.SETPOINT and not planner.committed:
            drone.position[2] = g.setpoint.position[2]  # holds FINAL's height; committed, it never gets down (the deck falls away)
        t += DT
    assert uncommits >= 2  # it did go back up before the budget ran out...
    assert g.kind is GuidanceKind.LAND and 20.0 <= t - entered <= 20.0 + s.final_wait_max_s + s.last_commit_timeout_s + 1.0  # ...then landed
    assert "the last commit (20 s in FINAL)" in planner.transitions[-1].reason


def test_the_last_commit_down_at_the_floor_but_pushed_off_centre_holds_there_until_centred(settings):
    """Gusts once pushed a last commit 0.63 m off on its way down, and it landed there once down: it now holds
    at the floor, centring, while beyond the re-centre limit (until ``last_commit_timeout_s``)."""
    s = settings.landing
    planner = landing_planner(settings, final_budget_s=1e-3)  # every commit after FINAL's first tick is the last
    drone = Fake([0.0, 0.0, 1.0])
    t, g = run(planner, drone, 30.0, until=lambda p, g: p.committed)  # on entering FINAL: not yet the last
    drone.position[0] = 0.5
    t, g = run(planner, drone, 30.0, t0=t, until=lambda p, g: not p.committed)
    t, g = run(planner, drone, 30.0, t0=t, until=lambda p, g: p.committed)  # the last
    drone.position = np.array([planner.touchdown.recentre_limit + 0.3, 0.0, s.touchdown_height - 0.02])
    assert s.last_commit_timeout_s > s.final_descent_timeout_s + 1.0
    t, g = run(planner, drone, s.final_descent_timeout_s + 1.0, t0=t, follow=False)  # past a commit's usual timeout
    assert g.kind is GuidanceKind.SETPOINT and planner.committed, "down but off the pad: hold at the floor, still committed"
    drone.position = np.array([0.02, 0.0, s.touchdown_height - 0.02])
    _, g = run(planner, drone, 0.2, t0=t, follow=False, until=lambda p, g: g.kind is GuidanceKind.LAND)
    assert g.kind is GuidanceKind.LAND and "the last commit" in planner.transitions[-1].reason


def test_a_committed_descent_timed_out_at_the_floor_lands_only_when_the_drone_is_down_there(settings):
    s = settings.landing
    for left_at, lands in ((s.touchdown_height - 0.02, True), (s.touchdown_height + 0.2, False)):
        planner = landing_planner(settings)
        drone = Fake([0.0, 0.0, 1.0])
        t, g = run(planner, drone, 30.0, until=lambda p, g: p.committed)
        t_commit = t
        while t - t_commit < s.final_descent_timeout_s - 0.5:  # never centred enough to sink: holds at the floor
            g = planner.step(t, drone.estimate(t), LandingInputs())
            drone.position = np.array([s.touchdown_radius + 0.01, 0.0, g.setpoint.position[2]])
            t += DT
        assert g.kind is GuidanceKind.SETPOINT and g.setpoint.position[2] == pytest.approx(s.touchdown_height)
        drone.position[2] = left_at  # down there, or left higher by a deck that fell away faster than it followed
        t, g = run(planner, drone, 1.0, t0=t, follow=False, until=lambda p, g: not p.committed or g.kind is GuidanceKind.LAND)
        assert t - t_commit == pytest.approx(s.final_descent_timeout_s, abs=2 * DT)
        if lands:
            assert g.kind is GuidanceKind.LAND and "timed out centring" in planner.transitions[-1].reason
        else:  # the drone's own descent from there would drift off the pad: back up, to commit again
            assert g.kind is GuidanceKind.SETPOINT and "the deck got away" in planner.transitions[-1].reason


def test_go_around_climbs_a_bounded_height_and_never_down(settings):
    s = settings.landing
    for start_z, expected in ((2.0, 3.0), (s.go_around_max_height - 0.3, s.go_around_max_height), (8.0, 8.0)):
        planner = landing_planner(settings)
        drone = Fake([3.0, 0.0, start_z], std=2.0)  # too unsure at any of these heights: goes around at once
        _, g = run(planner, drone, 0.02, follow=False)  # one tick
        assert planner.phase is Phase.GO_AROUND
        assert g.setpoint.position[2] == pytest.approx(max(expected, s.approach_height))


def test_low_battery_over_the_water_follows_the_pad_back_over_the_deck_before_landing(settings):
    planner, drone, t = _descending(settings)
    drone.position[:2] = [0.0, 0.4]
    drone.over_deck = 0.3  # the estimate says: probably over the water
    t, g = run(planner, drone, 0.1, t0=t, follow=False, inputs=LandingInputs(battery_percent=5.0))
    assert planner.phase is Phase.ABORT and g.kind is GuidanceKind.SETPOINT
    assert g.setpoint.position[:2] == (0.0, 0.0) and "back over it before landing" in planner.transitions[-1].reason
    drone.over_deck = 1.0
    _, g = run(planner, drone, 0.1, t0=t, inputs=LandingInputs(battery_percent=5.0))
    assert g.kind is GuidanceKind.SETPOINT and g.setpoint.velocity[2] < 0 and "guided descent" in planner.transitions[-1].reason


def test_search_timeout_falls_back(settings):
    planner = landing_planner(settings, search_timeout_s=2.0)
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


def test_a_landing_started_just_after_the_pad_left_the_view_flies_to_it_on_the_estimate(settings):
    planner = landing_planner(settings)
    drone = Fake([2.0, 1.0, 6.0], std=0.05, drift=0.0)
    drone.vision = False
    drone.last_fix = -0.8  # the wind swung the camera away 0.8 s ago
    _, g = run(planner, drone, 0.1)
    assert planner.phase is Phase.HORIZONTAL_APPROACH and "on the estimate" in planner.transitions[-1].reason
    drone.std = 2.0  # an estimate that has lost the pad for long: search
    planner = landing_planner(settings)
    run(planner, drone, 0.1)
    assert planner.phase is Phase.SEARCH


def test_the_committed_descent_waits_centred_at_touchdown_height_before_sinking_onto_the_deck(settings):
    s = settings.landing
    planner = landing_planner(settings)
    drone = Fake([0.0, 0.0, 1.0])
    t, g = run(planner, drone, 30.0, until=lambda p, g: p.committed)
    drone.position[:2] = [s.touchdown_radius + 0.01, 0.0]  # a gust: off-centre, though not enough to go back up
    t, g = run(planner, drone, 1.5, t0=t, follow=False)
    drone.position[2] = s.touchdown_height  # down at touchdown_height, off-centre: it holds there, not sinking
    t, g = run(planner, drone, 0.2, t0=t, follow=False)
    assert g.kind is GuidanceKind.SETPOINT and g.setpoint.position[2] == pytest.approx(s.touchdown_height) and g.setpoint.velocity[2] == 0.0
    drone.position[:2] = [0.0, 0.0]  # centred again: sinks onto the deck, and lands on contact
    t, g = run(planner, drone, 2.0, t0=t, until=lambda p, g: g.kind is GuidanceKind.LAND)
    assert g.kind is GuidanceKind.LAND and "on the deck" in planner.transitions[-1].reason


def test_the_approach_set_point_speeds_up_with_height_above_approach_speed_height(settings):
    """High up the footprint is wide and a pad out of view must be reached before its σ outgrows it: the
    set-point's speed grows in proportion to the height above ``approach_speed_height`` (and is the configured
    speed below it)."""
    s = settings.landing

    def ramp_speed(z):
        planner = landing_planner(settings)
        drone = Fake([6.0, 0.0, z])
        _, g = run(planner, drone, 0.5, follow=False)
        assert planner.phase is Phase.HORIZONTAL_APPROACH
        return float(np.linalg.norm(g.setpoint.velocity[:2]))

    assert ramp_speed(s.approach_speed_height * 0.8) == pytest.approx(s.approach_speed)
    assert ramp_speed(s.approach_speed_height * 2.5) == pytest.approx(2.5 * s.approach_speed)
