"""The thesis pipeline as written: each method on rendered frames (slow: denoising costs ~0.3 s a frame)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimation.features import fill_disc, thesis_edge_points
from estimation.hsv import segment, to_hsv
from estimation.methods import ellipse_method, image_yaw, thesis_position
from tests.vision.conftest import yaw_error_deg


def test_image_yaw_follows_spec_frames():
    assert image_yaw(np.array([0.0, -1.0])) == pytest.approx(0.0)  # arrow up: nose along the arrow
    assert image_yaw(np.array([1.0, 0.0])) == pytest.approx(math.pi / 2)  # arrow right: nose 90° left of it
    assert abs(image_yaw(np.array([0.0, 1.0]))) == pytest.approx(math.pi)


def test_fill_disc_closes_the_inner_shapes(render, settings):
    image, _ = render(0.0, 0.0, 1.5)
    green = segment(to_hsv(image), settings.vision.hsv_profiles["sim"].green)
    filled = fill_disc(green)
    assert filled.sum() > green.sum() * 1.1
    edge = thesis_edge_points(green, 100, 200, 3)
    feature, ellipse = ellipse_method(edge)
    assert ellipse.minor / ellipse.major > 0.98


def test_ellipse_method_at_3_m(render, thesis_pipeline):
    image, attitude = render(0.0, 0.0, 3.0)
    result = thesis_pipeline.process(image, attitude, 0.0)
    est = result.per_method["ellipse"]
    assert est is not None and est.yaw is None
    assert abs(est.z - 3.0) < 0.06 and abs(est.x) < 0.05 and abs(est.y) < 0.05
    assert result.method in ("ellipse", "arrow")


def test_arrow_and_corners_at_1_m(render, thesis_pipeline):
    image, attitude = render(0.0, 0.0, 1.0, yaw_deg=25.0, seed=2)
    result = thesis_pipeline.process(image, attitude, 0.0)
    arrow, corners = result.per_method["arrow"], result.per_method["corners"]
    assert arrow is not None and abs(yaw_error_deg(arrow.yaw, 25.0)) < 3.0
    assert abs(arrow.z - 1.0) < 0.05
    assert corners is not None and abs(yaw_error_deg(corners.yaw, 25.0)) < 3.0
    assert abs(corners.z - 1.0) < 0.08


def test_corners_yaw_is_ambiguous_by_half_a_turn(render, thesis_pipeline):
    """Fig. 5.10: the corners method only knows yaw in (−90°, 90°]."""
    image, attitude = render(0.0, 0.0, 1.0, yaw_deg=150.0, seed=2)
    corners = thesis_pipeline.process(image, attitude, 0.0).per_method["corners"]
    assert corners is not None
    assert -math.pi / 2 < corners.yaw <= math.pi / 2
    assert abs(yaw_error_deg(corners.yaw, 150.0 - 180.0)) < 3.0


def test_no_pad_reports_nothing(render, thesis_pipeline):
    image, attitude = render(4.0, 2.5, 2.0)
    result = thesis_pipeline.process(image, attitude, 0.0)
    assert result.estimate is None and result.method is None


def test_finds_the_pad_at_half_a_metre_as_the_thesis_code_does(render, thesis_pipeline):
    # At 0.5 m the ring runs out of the picture; the thesis' code still finds the pad (by the H's corners or the arrow).
    found = 0
    for k, yaw in enumerate((0.0, 50.0, 100.0, 150.0, -160.0, -110.0, -60.0, -20.0)):
        image, attitude = render(-0.15, 0.0, 0.5, yaw_deg=yaw, seed=40 + k)
        result = thesis_pipeline.process(image, attitude, 0.0)
        found += result.estimate is not None and abs(result.estimate.z - 0.5) < 0.25
    assert found == 8
