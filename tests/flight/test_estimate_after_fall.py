"""The EKF after an emergency: a fall never drives the estimate through the deck, and navdata is not locked out."""

from __future__ import annotations

import numpy as np

from estimation.ekf import PadEkf
from estimation.fused import InertialSample, VisionFix


def _hovering(settings, position, seconds=3.0, rng=None):
    rng = rng or np.random.default_rng(4)
    ekf = PadEkf(settings.ekf)
    t = 0.0
    while t < seconds:
        ekf.on_navdata(InertialSample(t, 0.0, 0.0, 0.3, rng.normal(0, 0.03, 3), altitude=float(position[2])))
        if round(t * 50) % 3 == 0:
            ekf.on_vision(VisionFix(t, np.asarray(position) + rng.normal(0, 0.01, 3), 0.0, np.diag([1e-4] * 4)))
        t = round(t + 0.02, 6)
    return ekf, t


def test_a_fall_onto_the_deck_ends_on_the_deck_not_below_it(settings):
    offset = settings.ekf.altitude_offset
    rng = np.random.default_rng(5)
    ekf, t = _hovering(settings, (0.1, 0.0, 1.5), rng=rng)
    z, vz = 1.5, 0.0
    lowest = np.inf
    while t < 12.0:  # motors cut: free fall, impact, then standing; vision gone (the pad is too close to see)
        if z > offset:
            vz -= 9.81 * 0.02
            z = max(offset, z + vz * 0.02)
            if z <= offset:
                vz = 0.0
        ekf.on_navdata(InertialSample(t, 0.0, 0.0, 0.3, np.array([0.0, 0.0, vz]) + rng.normal(0, 0.03, 3), altitude=z))
        estimate = ekf.estimate(t)
        lowest = min(lowest, float(estimate.position[2]))
        t = round(t + 0.02, 6)
    assert lowest >= offset - 1e-9  # before: the prediction fell through the deck to -4.6 m with σ 0.56 m
    estimate = ekf.estimate(t)
    assert abs(float(estimate.position[2]) - offset) < 0.03 and estimate.vertical_std < 0.1
    assert abs(float(estimate.velocity[2])) < 0.1
    assert float(ekf.estimate(t + 5.0).position[2]) >= offset  # nor does a long prediction sink below it


def test_an_ultrasound_height_the_model_cannot_follow_is_re_anchored_not_gated_out_for_good(settings):
    ekf, t = _hovering(settings, (0.1, 0.0, 1.5))
    for _ in range(50):  # 1 s of the ultrasound saying 0.6 m (a drop the still velocity never showed), no vision
        ekf.on_navdata(InertialSample(t, 0.0, 0.0, 0.3, np.zeros(3), altitude=0.6))
        t = round(t + 0.02, 6)
    estimate = ekf.estimate(t)
    assert abs(float(estimate.position[2]) - 0.6) < 0.05, estimate.position  # before: every reading gated out, 1.5 m kept
    assert ekf.stats.reinitialised >= 1
