"""A frame that shows the disc but not which way the pad is turned never reports x, y as if the yaw were 0.

At 2 m with the pad in an image corner (the H cut off by the frame edge)
the yaw is unresolved. Without a recent yaw the estimate is the centre of the
circle the drone is on, with a σ covering all of it; with a recent yaw it is
placed with that yaw, and says so.
"""

from __future__ import annotations

import math

import numpy as np

from daemon.core import FlightCore
from estimation.vision_types import PoseEstimate

TRUTH = (-0.40, -0.90, 2.0)
YAW_DEG = -110.0


def _mahalanobis_xy(estimate: PoseEstimate, truth) -> float:
    d = np.array([truth[0] - estimate.x, truth[1] - estimate.y])
    return float(d @ np.linalg.inv(np.asarray(estimate.covariance)[:2, :2]) @ d)


def test_unresolved_yaw_without_tracking_reports_the_circle_not_a_yaw_zero_point(render, default_pipeline):
    image, attitude = render(*TRUTH, yaw_deg=YAW_DEG)
    estimate = default_pipeline.process(image, attitude, 1.0).estimate
    assert estimate is not None and estimate.yaw is None and "no-yaw" in estimate.methods
    assert abs(estimate.z - TRUTH[2]) < 0.05  # the height is still measured
    assert _mahalanobis_xy(estimate, TRUTH) < 4.0  # the truth lies inside the stated uncertainty (before: ~120)
    distance = math.hypot(*TRUTH[:2])
    std = math.sqrt(estimate.covariance[0, 0])
    assert distance / math.sqrt(2) - 0.05 < std < distance  # wide enough for any yaw, not absurd


def test_unresolved_yaw_uses_a_recent_tracked_yaw_and_says_so(render, default_pipeline):
    centred, attitude = render(0.0, 0.0, 2.0, yaw_deg=YAW_DEG)
    first = default_pipeline.process(centred, attitude, 1.0).estimate
    assert first is not None and first.yaw is not None
    image, attitude = render(*TRUTH, yaw_deg=YAW_DEG)
    estimate = default_pipeline.process(image, attitude, 1.2).estimate
    assert estimate is not None and estimate.yaw is None and "tracked-yaw" in estimate.methods
    assert math.hypot(estimate.x - TRUTH[0], estimate.y - TRUTH[1]) < 0.1  # before: (-0.97, -0.15)-like, 0.9 m off
    assert _mahalanobis_xy(estimate, TRUTH) < 9.0
    stale = default_pipeline.process(image, attitude, 1.2 + 5.0).estimate  # that yaw is too old now
    assert stale is not None and "no-yaw" in stale.methods


def test_the_flight_core_never_lets_a_yaw_less_far_fix_move_the_estimate(settings, render, default_pipeline):
    """Consumers: the EKF drops a fix whose σ says "somewhere on a 1 m circle" rather than fusing a wrong point."""
    from tests.flight.test_core import nav, vision

    core = FlightCore(settings)
    t = 0.0
    while t < 1.0:  # an EKF tracking the drone at the truth
        core.on_navdata(nav(t, altitude=TRUTH[2] - settings.ekf.altitude_offset), t)
        core.on_vision(vision(t, TRUTH, yaw=math.radians(YAW_DEG)), t + settings.ekf.video_latency_s)
        t = round(t + 1 / 30, 6)
    image, attitude = render(*TRUTH, yaw_deg=YAW_DEG)
    result = default_pipeline.process(image, attitude, t + settings.ekf.video_latency_s)
    assert result.estimate is not None and "no-yaw" in result.estimate.methods
    core.on_navdata(nav(t, altitude=TRUTH[2] - settings.ekf.altitude_offset), t)
    core.on_vision(result, t + settings.ekf.video_latency_s)
    fused = core.fused_estimate(t + 0.05)
    assert math.hypot(fused.position[0] - TRUTH[0], fused.position[1] - TRUTH[1]) < 0.05
