"""Thesis §4.2 median+mean filter and §4.3 dead reckoning."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimation.dead_reckoning import DeadReckoning
from estimation.filters import MedianMeanFilter
from estimation.fused import InertialSample
from tests.conftest import shipped_settings

BASELINE = shipped_settings().filter


def test_median_then_mean_matches_eq_4_15():
    f = MedianMeanFilter(3, 3)
    xs = [1.0, 2.0, 10.0, 3.0, 4.0]
    outputs = [f.update(i, np.array([x, 0, 0]), None).position[0] for i, x in enumerate(xs)]
    medians = [1.0, 1.5, 2.0, 3.0, 4.0]  # median over the available window (warm-up uses fewer samples)
    expected = [np.mean(medians[max(0, i - 2) : i + 1]) for i in range(5)]
    assert outputs == pytest.approx(expected)


def test_impulse_outlier_is_suppressed():
    f = MedianMeanFilter(3, 3)
    for i in range(5):
        f.update(i, np.array([0.0, 0.0, 1.0]), 0.0)
    out = f.update(5, np.array([5.0, 5.0, 9.0]), 0.0)  # one false detection
    assert np.allclose(out.position, [0.0, 0.0, 1.0])


def test_yaw_filtered_across_the_wrap():
    f = MedianMeanFilter(3, 3)
    for i, yaw in enumerate([math.pi - 0.02, -math.pi + 0.02, math.pi - 0.01, -math.pi + 0.01]):
        out = f.update(i, np.zeros(3), yaw)
    assert abs(abs(out.yaw) - math.pi) < 0.03  # not averaged to 0


def test_nonfinite_input_is_refused():
    with pytest.raises(ValueError):
        MedianMeanFilter().update(0, np.array([math.nan, 0, 0]), None)


def _sample(t, yaw, v, alt=1.0):
    return InertialSample(t, 0.0, 0.0, yaw, np.array(v, dtype=float), altitude=alt)


def test_calibration_removes_bias_and_deadband_zeroes_jitter():
    dr = DeadReckoning(BASELINE.dead_reckoning.model_copy(update={"calibration_s": 1.0, "velocity_deadband": 0.02}))
    rng = np.random.default_rng(1)
    t = 0.0
    while not dr.add_calibration_sample(_sample(t, 0.0, [0.05 + rng.normal(0, 0.005), -0.03, 0.01])):
        t += 0.05
    assert dr.bias == pytest.approx([0.05, -0.03, 0.01], abs=0.005)
    dr.fix(t, np.array([0.0, 0.0, 1.0]), 0.0)
    for _ in range(100):  # 5 s standing still with the same biased readings
        t += 0.05
        state = dr.update(_sample(t, 0.0, [0.05 + rng.normal(0, 0.005), -0.03, 0.01]))
    assert np.allclose(state.position, [0.0, 0.0, 1.0], atol=1e-9)


def test_body_velocity_rotated_into_pad_frame_and_yaw_change_tracked():
    dr = DeadReckoning(BASELINE.dead_reckoning.model_copy(update={"calibration_s": 0.0, "velocity_deadband": 0.0}))
    # IMU heading reference is arbitrary (3.0 rad); the fix says the body yaw in L is +90°.
    dr.update(_sample(0.0, 3.0, [0, 0, 0]))
    dr.fix(0.0, np.zeros(3), math.pi / 2)
    t = 0.0
    for _ in range(20):  # 1 s flying forward at 1 m/s: nose points along +y_L
        t += 0.05
        state = dr.update(_sample(t, 3.0, [1.0, 0.0, 0.0]))
    assert state.position == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)
    # Now the IMU yaw crosses ±π while turning 0.4 rad counter-clockwise.
    imu = 3.0
    for _ in range(8):
        t += 0.05
        imu = math.remainder(imu + 0.05, 2 * math.pi)
        state = dr.update(_sample(t, imu, [0.0, 0.0, 0.0]))
    assert state.yaw == pytest.approx(math.pi / 2 + 0.4, abs=1e-9)


def test_gap_longer_than_max_step_is_not_integrated():
    dr = DeadReckoning(BASELINE.dead_reckoning.model_copy(update={"calibration_s": 0.0, "velocity_deadband": 0.0, "max_step_s": 0.5}))
    dr.fix(0.0, np.zeros(3), 0.0)
    state = dr.update(_sample(2.0, 0.0, [1.0, 0, 0]))
    assert state.position[0] == 0.0


def test_baseline_chain_tracks_then_dead_reckons_with_growing_uncertainty():
    from estimation.baseline import BaselineEstimator
    from estimation.fused import EstimateSource
    from tests.flight.helpers import circle_flight, navdata_from, vision_from

    est = BaselineEstimator(BASELINE.model_copy(update={"dead_reckoning": BASELINE.dead_reckoning.model_copy(update={"calibration_s": 0.0})}))
    rng = np.random.default_rng(0)
    errors, stds = [], []
    for i in range(500):  # 10 s at 50 Hz; vision at ~17 Hz for the first 6 s
        t = i * 0.02
        truth = circle_flight(t, heave_amp=0.0)
        est.on_navdata(navdata_from(truth, rng))
        if i % 3 == 0 and t < 6.0:
            est.on_vision(vision_from(truth, rng))
        out = est.estimate(t)
        if out is not None and t > 2.0:
            errors.append((t, np.linalg.norm(out.position[:2] - truth.position[:2]), out.source))
            stds.append(out.horizontal_std)
    with_vision = [e for t, e, src in errors if t < 6.0]
    assert np.median(with_vision) < 0.1  # the thesis chain lags (filter delay) but follows
    assert all(src is EstimateSource.DEAD_RECKONING for t, _, src in errors if t > 6.6)
    assert stds[-1] > 2 * stds[len(with_vision) // 2]
    assert errors[-1][1] < 0.5  # 4 s of dead reckoning on good velocities
