"""Our Halir–Flusser fit against OpenCV's fitEllipse, and its refusals."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings as hsettings, strategies as st

from estimation.ellipse import EllipseFitError, algebraic_residuals, fit_ellipse


def ellipse_points(cx, cy, a, b, theta, n, noise, seed, arc=2 * math.pi):
    t = np.linspace(0.0, arc, n, endpoint=False)
    x = cx + a * np.cos(t) * math.cos(theta) - b * np.sin(t) * math.sin(theta)
    y = cy + a * np.cos(t) * math.sin(theta) + b * np.sin(t) * math.cos(theta)
    return np.column_stack((x, y)) + np.random.default_rng(seed).normal(0.0, noise, (n, 2))


@hsettings(max_examples=40, deadline=None)
@given(
    cx=st.floats(50, 600), cy=st.floats(50, 300), a=st.floats(10, 300), ratio=st.floats(0.3, 1.0),
    theta=st.floats(0, math.pi), seed=st.integers(0, 1000),
)
def test_matches_opencv_fit_ellipse(cx, cy, a, ratio, theta, seed):
    pts = ellipse_points(cx, cy, a, a * ratio, theta, 80, 0.3, seed)
    ours = fit_ellipse(pts)
    (ocx, ocy), (w, h), _ = cv2.fitEllipse(pts.astype(np.float32))
    tol = 0.02 * a + 0.2
    assert abs(ours.cx - ocx) < tol and abs(ours.cy - ocy) < tol
    assert abs(2 * ours.major - max(w, h)) < 2 * tol
    assert abs(2 * ours.minor - min(w, h)) < 2 * tol


def test_recovers_exact_parameters_without_noise():
    pts = ellipse_points(312.25, 181.5, 120.0, 80.0, 0.4, 60, 0.0, 0)
    e = fit_ellipse(pts)
    assert e.cx == pytest.approx(312.25, abs=1e-6)
    assert e.cy == pytest.approx(181.5, abs=1e-6)
    assert e.major == pytest.approx(120.0, abs=1e-6)
    assert e.minor == pytest.approx(80.0, abs=1e-6)
    assert e.angle == pytest.approx(0.4, abs=1e-6)
    assert np.abs(algebraic_residuals(np.array(e.conic), pts)).max() < 1e-6


def test_partial_arc_still_fits():
    pts = ellipse_points(100.0, 100.0, 200.0, 200.0, 0.0, 50, 0.05, 1, arc=math.pi / 2)
    e = fit_ellipse(pts)
    assert e.radius == pytest.approx(200.0, rel=0.01)


@pytest.mark.parametrize(
    "points, message",
    [
        (np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]), "at least 5"),
        (np.array([[float(i), 2.0 * i] for i in range(10)]), "collinear"),
        (np.zeros((10, 2)), "coincide"),
    ],
)
def test_refuses_degenerate_points(points, message):
    with pytest.raises(EllipseFitError, match=message):
        fit_ellipse(points)


def test_fit_is_ellipse_specific():
    """Like the paper says: whatever the points, the answer is an ellipse (4ac - b² = 1), never a hyperbola."""
    t = np.linspace(-2, 2, 40)
    e = fit_ellipse(np.column_stack((np.cosh(t), np.sinh(t))))
    a, b, c = e.conic[:3]
    assert 4 * a * c - b * b > 0


def test_an_edge_is_read_from_a_window_centred_on_it():
    """A step blurred over 4 px, searched ±3 px from a start 2 px inside it (a blurred or shadowed disc's colour
    mask shrinks): one pass takes a point on the ramp for the outside level, and the half-way crossing moves inwards
    with it; a second pass centred on the first crossing sees both plateaus. Far discs in blur were 5 % small
    (heights 5 % long) this way."""
    from estimation.features import refine_edge_points

    edge = 40.3
    columns = np.arange(80, dtype=np.float32)
    profile = 200.0 - 150.0 * np.clip((columns - edge) / 4.0 + 0.5, 0.0, 1.0)  # inside bright, a 4-px linear ramp
    scalar = np.repeat(profile[None, :], 20, axis=0).astype(np.float32)
    start, outward = np.array([[edge - 2.0, 10.0]]), np.array([[1.0, 0.0]])
    once = refine_edge_points(scalar, start, outward, 3.0).points[0, 0]
    twice = refine_edge_points(scalar, start, outward, 3.0, passes=2).points[0, 0]
    assert once - edge < -0.5
    assert abs(twice - edge) < 0.1


def test_an_edges_ramp_width_grows_with_its_blur():
    """The width of a step's ramp from its 75 % to its 25 % level is half a linear ramp's length (a pixel's
    interpolation widens a sharp one a little): it is what tells a blurred frame, whose corners turn the pattern,
    from a sharp one."""
    from estimation.features import refine_edge_points

    columns = np.arange(80, dtype=np.float32)
    widths = []
    for length in (0.5, 2.0, 4.0):
        profile = 200.0 - 150.0 * np.clip((columns - 40.3) / length + 0.5, 0.0, 1.0)
        scalar = np.repeat(profile[None, :], 20, axis=0).astype(np.float32)
        widths.append(float(refine_edge_points(scalar, np.array([[40.0, 10.0]]), np.array([[1.0, 0.0]]), 3.0, passes=2, ramp=True).ramp_px[0]))
    assert widths[0] < 0.8
    assert np.allclose(widths[1:], [1.0, 2.0], atol=0.1)


def test_pooled_profiles_find_an_edge_that_noise_hides_from_each_point():
    """A 12-DN step under 8 DN of noise: one point's profile crosses its half-way level several times or misses
    the contrast, so most points are dropped; the mean of 8 neighbours' profiles finds the edge, one point per
    run, and where every point's is found the pooled edge is as true (within 0.15 px)."""
    from estimation.features import refine_edge_points, refine_pooled_edge_points

    rng = np.random.default_rng(7)
    columns = np.arange(60, dtype=np.float64)
    edge = 30.4
    clean = 120.0 - 12.0 * np.clip(columns - edge + 0.5, 0.0, 1.0)
    scalar = (clean[None, :] + rng.normal(0.0, 8.0, (200, 60))).astype(np.float32)
    points = np.column_stack((np.full(160, 30.0), np.arange(20, 180, dtype=np.float64)))
    normals = np.tile([1.0, 0.0], (160, 1))
    alone = refine_edge_points(scalar, points, normals, 3.0, min_contrast=5.0, passes=2)
    pooled = refine_pooled_edge_points(scalar, points, normals, 8, 3.0, min_contrast=5.0)
    assert len(alone.points) < 0.5 * len(points)
    assert len(pooled.points) >= 0.8 * (len(points) // 8) and len(pooled.kept) == len(pooled.points)
    assert abs(float(np.median(pooled.points[:, 0])) - edge) < 0.15
    # A run's point is the mean of its points: 160 points, 8 a run, 20 runs, each in the run's middle row.
    assert np.all(np.isin(pooled.points[:, 1], points[:, 1].reshape(20, 8).mean(axis=1)))
    sharp = np.repeat(clean[None, :], 200, axis=0).astype(np.float32)
    exact = refine_pooled_edge_points(sharp, points[:157], normals[:157], 8, 3.0, min_contrast=5.0)
    assert len(exact.points) == 19  # the 5 points left over make no run
    assert np.allclose(exact.points[:, 0], refine_edge_points(sharp, points[:1], normals[:1], 3.0, min_contrast=5.0, passes=2).points[0, 0], atol=1e-6)
