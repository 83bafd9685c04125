"""EKF: convergence, latency compensation by state history, deck heave, dead-reckoning fallback."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimation.ekf import PadEkf
from estimation.fused import EstimateSource, VisionFix
from tests.conftest import shipped_settings
from tests.flight.helpers import circle_flight, navdata_from, vision_from

EKF = shipped_settings().ekf

NAV_DT = 1 / 50
VISION_EVERY = 3  # ~16.7 Hz vision
LATENCY = 0.1


def fly(ekf: PadEkf, duration: float, seed: int = 0, vision_until: float | None = None, stamp_at_arrival: bool = False, heave_amp: float = 0.15):
    """Run the filter over a circle flight; return (truth, estimate) pairs at each navdata step after 3 s."""
    rng = np.random.default_rng(seed)
    pending: list[tuple[float, VisionFix]] = []
    pairs = []
    n = int(duration / NAV_DT)
    for i in range(n):
        t = i * NAV_DT
        truth = circle_flight(t, heave_amp=heave_amp)
        ekf.on_navdata(navdata_from(truth, rng))
        if i % VISION_EVERY == 0 and (vision_until is None or t < vision_until):
            fix = vision_from(truth, rng)
            pending.append((t + LATENCY, fix))
        while pending and pending[0][0] <= t + 1e-9:
            arrival, fix = pending.pop(0)
            if stamp_at_arrival:
                fix = VisionFix(arrival, fix.position, fix.yaw, fix.covariance)
            ekf.on_vision(fix)
        if t > 3.0:
            pairs.append((truth, ekf.estimate(t)))
    return pairs


def rms(pairs, axis):
    return math.sqrt(np.mean([(est.position[axis] - tr.position[axis]) ** 2 for tr, est in pairs]))


def test_converges_and_tracks_a_moving_drone():
    pairs = fly(PadEkf(EKF), 12.0)
    assert rms(pairs, 0) < 0.02 and rms(pairs, 1) < 0.02 and rms(pairs, 2) < 0.02
    yaw_err = [abs(math.remainder(est.yaw - tr.yaw, 2 * math.pi)) for tr, est in pairs]
    assert max(yaw_err) < 0.05
    assert all(est.source is EstimateSource.VISION for _, est in pairs)


def test_latency_compensation_beats_stamping_at_arrival():
    compensated = fly(PadEkf(EKF), 12.0, seed=3)
    naive = fly(PadEkf(EKF), 12.0, seed=3, stamp_at_arrival=True)
    # The drone moves at ~0.8 m/s: 100 ms of unmodelled latency is ~8 cm of lag.
    err_c = math.hypot(rms(compensated, 0), rms(compensated, 1))
    err_n = math.hypot(rms(naive, 0), rms(naive, 1))
    assert err_c < 0.5 * err_n


def test_tracks_deck_heave_separately_from_drone_height():
    pairs = fly(PadEkf(EKF.model_copy(update={"heave_period_s": 7.0})), 20.0, seed=5, heave_amp=0.2)
    late = pairs[len(pairs) // 2 :]
    heave_err = [est.deck_heave - tr.heave for tr, est in late]
    rate_err = [est.deck_heave_rate - tr.heave_rate for tr, est in late]
    assert math.sqrt(np.mean(np.square(heave_err))) < 0.05
    assert math.sqrt(np.mean(np.square(rate_err))) < 0.06


def test_falls_back_to_dead_reckoning_with_growing_covariance():
    pairs = fly(PadEkf(EKF), 10.0, seed=7, vision_until=6.0)
    before = [est for tr, est in pairs if tr.t < 6.0]
    after = [(tr, est) for tr, est in pairs if tr.t > 7.0]
    assert before[-1].source is EstimateSource.VISION
    assert all(est.source is EstimateSource.DEAD_RECKONING for _, est in after)
    stds = [est.horizontal_std for _, est in after]
    assert stds[-1] > stds[0] > before[-1].horizontal_std  # uncertainty grows honestly
    tr, est = after[-1]  # 4 s of dead reckoning from good velocities stays close
    assert np.linalg.norm(est.position[:2] - tr.position[:2]) < 0.3
    assert est.vision_age_s > 3.5


def test_outlier_fix_is_gated_and_consistent_disagreement_reinitialises():
    ekf = PadEkf(EKF)
    fly(ekf, 4.0, seed=9)
    t = 4.0
    z = ekf.estimate(t).position[2]  # same height: only the horizontal position disagrees
    yaw_before = ekf.estimate(t).yaw
    far = VisionFix(t, np.array([3.0, -3.0, z]), 0.0, np.diag([1e-4] * 4))
    assert ekf.on_vision(far) is False
    assert ekf.stats.vision_rejected == 1
    # A burst of the same false detection, shorter than reinit_after_s: still rejected.
    for k in range(6):
        assert ekf.on_vision(VisionFix(t + 0.05 * (k + 1), np.array([3.0, -3.0, z]), 0.0, np.diag([1e-4] * 4))) is False
    assert ekf.stats.reinitialised == 0
    # Persisting and self-consistent for over a second: we are the outlier, restart on vision.
    for k in range(20):
        ekf.on_vision(VisionFix(t + 0.35 + 0.05 * k, np.array([3.0, -3.0, z]), 0.0, np.diag([1e-4] * 4)))
    assert ekf.stats.reinitialised == 1
    assert ekf.estimate(t + 1.4).position[0] == pytest.approx(3.0, abs=0.05)
    # The restart took the fixes' yaw (0): the frame turned by minus the yaw it had, which frame_turn reports.
    assert ekf.frame_turn == pytest.approx(math.remainder(-yaw_before, 2 * math.pi), abs=0.05)


def test_fix_contradicting_the_ultrasound_or_unsure_is_dropped():
    ekf = PadEkf(EKF)
    fly(ekf, 4.0, seed=4)
    t = 3.99
    est = ekf.estimate(t)
    ghost = VisionFix(t, np.array([est.position[0], est.position[1], est.position[2] + 0.8]), 0.0, np.diag([1e-4] * 4))
    assert "ultrasound" in ekf.plausible(ghost)
    assert ekf.on_vision(ghost) is False
    unsure = VisionFix(t, est.position, 0.0, np.diag([4.0, 4.0, 1e-4, 1e-4]))
    assert "stated std" in ekf.plausible(unsure)
    assert ekf.plausible(VisionFix(t, est.position, est.yaw, np.diag([1e-4] * 4))) is None


def test_fix_older_than_history_is_dropped_not_misapplied():
    ekf = PadEkf(EKF.model_copy(update={"history_s": 0.3}))
    fly(ekf, 4.0, seed=11)
    old = VisionFix(1.0, np.zeros(3), 0.0, np.diag([1e-4] * 4))
    assert ekf.on_vision(old) is False
    assert ekf.stats.vision_too_old == 1


def test_estimate_does_not_mutate_the_filter():
    ekf = PadEkf(EKF)
    fly(ekf, 4.0, seed=2)
    a = ekf.estimate(4.5)
    ekf.estimate(9.0)
    b = ekf.estimate(4.5)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.covariance, b.covariance)


def test_a_single_flipped_first_fix_does_not_seed_the_filter():
    ekf = PadEkf(EKF)
    cov = np.diag([0.04**2] * 3 + [0.01**2])
    flipped = VisionFix(0.0, np.array([1.1, -1.8, 3.5]), 2.6, cov)  # the 180°-ambiguous solution
    assert ekf.on_vision(flipped) is False and not ekf.initialised
    for k in range(3):
        ekf.on_vision(VisionFix(0.03 * (k + 1), np.array([1.1, 1.84, 3.5]), -1.6, cov))
    assert ekf.initialised
    assert ekf.estimate(0.1).position[1] == pytest.approx(1.84, abs=0.05)


def test_learns_the_heave_period_from_a_prior_two_seconds_off():
    ekf = PadEkf(EKF.model_copy(update={"heave_period_s": 8.0}))
    rng = np.random.default_rng(6)
    for i in range(int(40.0 / NAV_DT)):
        t = i * NAV_DT
        truth = circle_flight(t, heave_amp=0.4, heave_period=6.0)
        ekf.on_navdata(navdata_from(truth, rng))
        if i % VISION_EVERY == 0:
            ekf.on_vision(vision_from(truth, rng))
    assert ekf.estimate(t).deck_heave_period_s == pytest.approx(6.0, abs=0.4)


def test_fixes_half_a_turn_off_are_used_half_turned_never_flipping_the_filter():
    """Where the arrow is out of view vision may pick the wrong half turn of the symmetric H; the filter, which
    integrates the IMU's yaw, uses such fixes turned back and never flips in flight (two seconds of them, well beyond
    reinit_after_s, restarted it on the flipped frame before)."""
    ekf = PadEkf(EKF)
    rng = np.random.default_rng(12)
    for i in range(int(8.0 / NAV_DT)):
        t = i * NAV_DT
        truth = circle_flight(t)
        ekf.on_navdata(navdata_from(truth, rng))
        if i % VISION_EVERY == 0:
            fix = vision_from(truth, rng)
            if t > 5.0:  # the wrong half turn: the body seen at (−x, −y) with the yaw half a turn round
                fix = VisionFix(fix.t, fix.position * np.array([-1.0, -1.0, 1.0]), math.remainder(fix.yaw + math.pi, 2 * math.pi), fix.covariance)
            ekf.on_vision(fix)
    est = ekf.estimate(t)
    assert ekf.stats.reinitialised == 0 and est.source is EstimateSource.VISION
    assert np.linalg.norm(est.position[:2] - truth.position[:2]) < 0.05
    assert abs(math.remainder(est.yaw - truth.yaw, 2 * math.pi)) < 0.05


def test_high_up_a_less_sure_fix_still_counts_and_starts_the_filter():
    """At 9 m, 7 m off-centre, honest fixes state 0.6 m: they start the filter (the drop limit grows with the
    fix's height, the start's cluster with the fixes' own std) though the same std at 1 m is dropped."""
    s = EKF
    ekf = PadEkf(s)
    std = 0.6
    cov = np.diag([std**2, std**2, 0.3**2, 0.02**2])
    assert "stated std" in ekf.plausible(VisionFix(0.0, np.array([-7.0, -1.0, 1.0]), 0.3, cov))
    assert std < s.max_fix_std + s.max_fix_std_per_m * 9.0
    rng = np.random.default_rng(3)
    for k in range(3):
        noisy = np.array([-7.0, -1.0, 9.0]) + np.append(rng.normal(0.0, std, 2), 0.0)
        assert ekf.plausible(VisionFix(0.07 * k, noisy, 0.3, cov)) is None
        ekf.on_vision(VisionFix(0.07 * k, noisy, 0.3, cov))
    assert ekf.initialised


def test_a_fix_whose_covariance_is_not_positive_is_dropped_with_the_reason():
    """A negative variance (or a correlation beyond ±1) reads as a tiny Mahalanobis distance for any error: such a
    fix, once fused, took the filter 15 m off in a second."""
    ekf = PadEkf(EKF)
    indefinite = np.array([[1e-4, 0.0, 0.0, 0.0], [0.0, 2e-4, 0.0, -1.7e-3], [0.0, 0.0, 2e-4, 0.0], [0.0, -1.7e-3, 0.0, 6e-4]])
    assert np.linalg.eigvalsh(indefinite)[0] < 0
    fix = VisionFix(0.0, np.array([0.0, -0.12, 0.34]), 0.17, indefinite)
    assert "not positive semi-definite" in ekf.plausible(fix)
    assert not ekf.on_vision(fix) and ekf.stats.vision_rejected == 1
    assert ekf.plausible(VisionFix(0.0, np.array([0.0, -0.12, 0.34]), 0.17, np.diag([1e-4, 2e-4, 2e-4, 6e-4]))) is None

