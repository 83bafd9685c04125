"""EKF measurement models of the yaw-free vision fixes: relative position, and the yaw modulo 180°."""

from __future__ import annotations

import math

import numpy as np

from estimation.ekf import PadEkf
from estimation.fused import AmbiguousFix, RelativeFix, VisionFix
from tests.conftest import shipped_settings
from tests.flight.helpers import Truth, circle_flight, navdata_from, vision_from

NAV_DT = 1 / 50
VISION_EVERY = 3
EKF = shipped_settings().ekf


def relative_from(truth: Truth, rng: np.random.Generator, std: float = 0.02) -> RelativeFix:
    """The pad relative to the body in the level body frame: Rz(yaw)ᵀ · (0 − p), z = −height."""
    c, s = math.cos(truth.yaw), math.sin(truth.yaw)
    px, py, pz = truth.position
    rel = np.array([-(c * px + s * py), s * px - c * py, -pz]) + rng.normal(0, std, 3)
    return RelativeFix(truth.t, rel, np.eye(3) * std**2)


def ambiguous_from(truth: Truth, rng: np.random.Generator, std: float = 0.02) -> AmbiguousFix:
    """Both half-turns of a full fix: the twin turns the body position about the pad centre and the yaw by π."""
    fix = vision_from(truth, rng, std)
    twin_position = np.array([-fix.position[0], -fix.position[1], fix.position[2]])
    twin = VisionFix(fix.t, twin_position, math.remainder(fix.yaw + math.pi, 2 * math.pi), fix.covariance)
    order = (twin, fix) if rng.random() < 0.5 else (fix, twin)  # the pipeline's order says nothing
    return AmbiguousFix(fix.t, order)


def fly(ekf: PadEkf, duration: float, make_fix, full_until: float, seed: int = 0, bias=(0.0, 0.0)):
    """Full fixes until ``full_until``, then ``make_fix``'s kind; (truth, estimate) pairs after it.

    ``bias`` is a drift of the optical flow (m/s: the ship moving under the drone), which only vision corrects.
    """
    rng = np.random.default_rng(seed)
    pairs = []
    for i in range(int(duration / NAV_DT)):
        t = i * NAV_DT
        truth = circle_flight(t)
        ekf.on_navdata(navdata_from(truth, rng, bias=bias))
        if i % VISION_EVERY == 0:
            fix = vision_from(truth, rng) if t < full_until else make_fix(truth, rng)
            if fix is not None:
                ekf.on_vision(fix)
        if t > full_until + 1.0:
            pairs.append((truth, ekf.estimate(t)))
    return pairs


def horizontal_errors(pairs) -> np.ndarray:
    return np.array([math.hypot(*(est.position[:2] - tr.position[:2])) for tr, est in pairs])


def test_relative_fixes_hold_the_position_with_the_filters_yaw():
    # Full fixes for 2 s, then only the disc (no yaw) for 10 s while the drone circles and turns over a ship
    # that moves at 0.15 m/s under it (what the optical flow cannot tell).
    ekf = PadEkf(EKF)
    pairs = fly(ekf, 12.0, relative_from, full_until=2.0, bias=(0.15, 0.0))
    errors = horizontal_errors(pairs)
    assert float(np.percentile(errors, 90)) < 0.05
    # They bound the stated uncertainty (only the yaw's slow random walk, turned by the distance from the pad's
    # centre, still grows); without them it grows as dead reckoning's does.
    blind = fly(PadEkf(EKF), 12.0, lambda truth, rng: None, full_until=2.0, bias=(0.15, 0.0))
    assert blind[-1][1].horizontal_std > 2 * pairs[-1][1].horizontal_std
    assert ekf.stats.vision_applied > 150


def test_relative_fixes_do_not_start_the_filter():
    ekf = PadEkf(EKF)
    rng = np.random.default_rng(1)
    for i in range(30):
        truth = circle_flight(i * 0.06)
        ekf.on_navdata(navdata_from(truth, rng))
        assert ekf.on_vision(relative_from(truth, rng)) is False
    assert not ekf.initialised


def test_ambiguous_fixes_take_the_half_turn_the_filters_yaw_supports():
    ekf = PadEkf(EKF)
    pairs = fly(ekf, 12.0, ambiguous_from, full_until=2.0, seed=2)
    errors = horizontal_errors(pairs)
    yaw_errors = [abs(math.remainder(est.yaw - tr.yaw, 2 * math.pi)) for tr, est in pairs]
    assert float(np.percentile(errors, 90)) < 0.05 and max(yaw_errors) < 0.1


def test_ambiguous_fix_with_an_unsure_filter_yaw_is_not_fused():
    ekf = PadEkf(EKF)
    rng = np.random.default_rng(4)
    truth = circle_flight(0.0)
    ekf.on_navdata(navdata_from(truth, rng))
    for k in range(3):  # start on position-only fixes: the filter's yaw is unknown
        fix = vision_from(truth, rng)
        ekf.on_vision(VisionFix(fix.t + 0.01 * k, fix.position, None, fix.covariance))
    assert ekf.initialised
    before = ekf.estimate(0.05)
    assert ekf.on_vision(ambiguous_from(circle_flight(0.05), rng)) is False
    after = ekf.estimate(0.05)
    assert np.allclose(before.position, after.position) and before.yaw == after.yaw


def test_start_on_ambiguous_fixes_then_the_arrow_sets_the_half_turn():
    # Low over the pad with the arrow out of view: the filter may start on either half-turn, and the first
    # full fix (the arrow comes into view) puts it on the right one at once, without waiting for reinit_after_s.
    ekf = PadEkf(EKF)
    rng = np.random.default_rng(5)
    t = 0.0
    for i in range(40):
        t = i * NAV_DT * VISION_EVERY
        truth = circle_flight(t)
        ekf.on_navdata(navdata_from(truth, rng))
        ekf.on_vision(ambiguous_from(truth, rng))
    assert ekf.initialised
    truth = circle_flight(t + 0.06)
    ekf.on_navdata(navdata_from(truth, rng))
    assert ekf.on_vision(vision_from(truth, rng))
    est = ekf.estimate(truth.t)
    assert abs(math.remainder(est.yaw - truth.yaw, 2 * math.pi)) < 0.05
    assert math.hypot(*(est.position[:2] - truth.position[:2])) < 0.06
