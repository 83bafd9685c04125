"""The shortcuts that make the default pipeline fast must not change what it sees.

The colour window must hold every pixel of the colour that matters (and
tracing the disc's outline in it must find the frame's), the
closed-form pose maths must match the general matrix forms, and the
homography-mapped yaw correlation must match the per-point projection,
and the small-sample statistics and the scalar form of the tilt terms must be
numpy's to the bit.
"""

from __future__ import annotations

import math
import warnings

import cv2
import numpy as np
import pytest

from estimation.features import disc_contour
from estimation.frames import body_to_pad, rot_z, wrap_angle
from estimation.hsv import colour_window, segment, to_hsv
from estimation.pose import Similarity, _solve3, body_pose, fit_circle, pose_jacobian, tilt_sensitivity
from estimation.stats import mean, median, std
from estimation.yaw import _grid_pixels, polar_grid


@pytest.mark.parametrize("step", [2, 4])
@pytest.mark.parametrize("seed", range(6))
def test_colour_window_holds_every_blob_worth_finding(settings, step, seed):
    rng = np.random.default_rng(seed)
    green = settings.vision.hsv_profiles["sim"].green
    image = np.full((360, 640, 3), (90, 90, 90), np.uint8)
    pad_green = tuple(int(c) for c in cv2.cvtColor(np.array([[[60, 240, 100]]], np.uint8), cv2.COLOR_HSV2BGR)[0, 0])
    for _ in range(rng.integers(1, 4)):
        centre = (int(rng.integers(0, 640)), int(rng.integers(0, 360)))
        cv2.ellipse(image, centre, (int(rng.integers(4, 120)), int(rng.integers(4, 120))), float(rng.uniform(0, 180)), 0, 360, pad_green, -1)
    full = segment(to_hsv(image), green)
    window = colour_window(image, green, margin_px=step, step=step)
    assert window is not None
    inside = np.zeros_like(full)
    inside[window] = full[window]
    # Blobs of at least min_disc_area_px are whole inside the window.
    count, labels, stats, _ = cv2.connectedComponentsWithStats(full)
    for k in range(1, count):
        if stats[k, cv2.CC_STAT_AREA] >= settings.vision.default.min_disc_area_px:
            assert np.array_equal(inside[labels == k], full[labels == k])


def test_colour_window_none_without_the_colour(settings):
    image = np.full((360, 640, 3), (90, 90, 90), np.uint8)
    assert colour_window(image, settings.vision.hsv_profiles["sim"].green, 16) is None


def test_cofactor_solve_matches_numpy_and_refuses_singular():
    rng = np.random.default_rng(3)
    for _ in range(50):
        j = rng.normal(size=(20, 3))
        a, b = j.T @ j, rng.normal(size=3)
        assert np.allclose(_solve3(a, b), np.linalg.solve(a, b), rtol=1e-10, atol=1e-12)
    with pytest.raises(np.linalg.LinAlgError):
        _solve3(np.ones((3, 3)), np.ones(3))


def test_circle_fit_recovers_a_noisy_arc():
    rng = np.random.default_rng(4)
    angles = rng.uniform(0.3, 2.5, 80)  # a short arc: the ill-conditioned case
    w = np.column_stack((0.1 + 0.5 * np.cos(angles), -0.2 + 0.5 * np.sin(angles))) + rng.normal(0, 1e-4, (80, 2))
    params, res = fit_circle(w, 0.25)
    assert params == pytest.approx([2.0, 0.1, -0.2], abs=2e-3)
    assert np.sqrt(np.mean(res**2)) < 2e-4


def _body_pose_matrix_form(scale, yaw, tx, ty, roll, pitch, camera):
    h = 1.0 / scale
    c_l = rot_z(yaw)[:2, :2] @ (-np.array([tx, ty]) * h)
    body = np.array([c_l[0], c_l[1], h]) - body_to_pad(roll, pitch, yaw) @ camera.offset_vector
    return np.array([*body, wrap_angle(yaw)])


def test_closed_form_pose_and_jacobian_match_the_matrix_forms(camera):
    rng = np.random.default_rng(5)
    for _ in range(30):
        s, yaw, tx, ty = rng.uniform(0.1, 3.0), rng.uniform(-3, 3), *rng.normal(0, 0.3, 2)
        roll, pitch = rng.normal(0, 0.1, 2)
        assert np.allclose(body_pose(s, yaw, tx, ty, roll, pitch, camera), _body_pose_matrix_form(s, yaw, tx, ty, roll, pitch, camera), atol=1e-12)
        sim = Similarity(s, yaw, tx, ty, np.eye(4), 0.0)
        jac = pose_jacobian(sim, roll, pitch, camera)
        x0 = np.array([s, yaw, tx, ty, roll, pitch])
        for k in range(6):
            e = np.zeros(6)
            e[k] = 1e-6
            plus, minus = _body_pose_matrix_form(*(x0 + e)[:4], *(x0 + e)[4:], camera), _body_pose_matrix_form(*(x0 - e)[:4], *(x0 - e)[4:], camera)
            numeric = (plus - minus) / 2e-6
            numeric[3] = 1.0 if k == 1 else 0.0
            assert np.allclose(jac[:, k], numeric, atol=1e-5), k


def test_homography_grid_matches_per_point_projection(settings, camera):
    from estimation.pose import from_level_plane

    grid = polar_grid(settings.pad, 360, 0.008)
    for scale, tx, ty, roll, pitch in ((0.5, 0.1, -0.05, 0.02, -0.03), (3.0, 0.3, 0.2, -0.05, 0.04), (0.1, 0.0, 0.0, 0.0, 0.0)):
        mx, my = _grid_pixels(grid, scale, tx, ty, roll, pitch, camera)
        px, py = grid.xy
        w = np.column_stack((scale * px.ravel() + tx, scale * py.ravel() + ty))
        pix = from_level_plane(w, camera, roll, pitch)
        assert np.allclose(mx.ravel(), pix[:, 0], atol=1e-3) and np.allclose(my.ravel(), pix[:, 1], atol=1e-3)


def _same(a: float, b: float) -> bool:
    """Equal to the bit: NaN to NaN, and -0.0 apart from 0.0."""
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))


def test_small_sample_statistics_are_numpys_to_the_bit():
    rng = np.random.default_rng(6)
    samples = [np.zeros(0), np.array([-0.0]), np.array([-0.0, -0.0]), np.array([1.0, np.nan, 2.0]), np.array([5e-324, -5e-324])]
    for n in list(range(1, 40)) + [255, 256, 3001]:
        samples += [rng.normal(0.0, 50.0, n), np.round(rng.normal(0.0, 3.0, n)) * rng.choice([-1.0, 1.0], n), rng.integers(0, 256, n).astype(np.uint8)]
    for values in samples:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # numpy warns for an empty sample
            assert _same(median(values), float(np.median(values))), values
            if values.dtype == np.float64:
                assert _same(mean(values), float(np.mean(values))), values
                assert _same(std(values), float(np.std(values))), values
                assert _same(mean(values > 0), float(np.mean(values > 0))), values  # a share of True
    assert math.isnan(mean(np.zeros(0, bool)))


@pytest.mark.parametrize("seed", range(4))
def test_disc_contour_traced_in_the_window_is_the_frames(seed):
    """Blobs cut by the window's edge (a thin one can escape the sparse first look) keep the frame's outline."""
    rng = np.random.default_rng(seed)
    for _ in range(50):
        window = (slice(int(rng.integers(0, 60)), int(rng.integers(300, 361))), slice(int(rng.integers(0, 100)), int(rng.integers(500, 641))))
        inside = np.zeros((window[0].stop - window[0].start, window[1].stop - window[1].start), np.uint8)
        for _ in range(int(rng.integers(1, 5))):
            centre = (int(rng.integers(-30, inside.shape[1] + 30)), int(rng.integers(-30, inside.shape[0] + 30)))
            cv2.circle(inside, centre, int(rng.integers(5, 90)), 255, -1)
        green = np.zeros((360, 640), np.uint8)
        green[window] = inside
        whole, part = disc_contour(green, 20.0), disc_contour(green, 20.0, window)
        assert (whole is None and part is None) or np.array_equal(whole, part)


def _tilt_sensitivity_one_axis_at_a_time(sim, pitch, pad_radius):
    """tilt_sensitivity as numpy arrays, one tilt axis at a time (its first form)."""
    angles = np.arange(8) * np.pi / 4
    px, py = np.cos(angles) * pad_radius, np.sin(angles) * pad_radius
    alpha, beta = sim.scale * math.cos(sim.yaw), sim.scale * math.sin(sim.yaw)
    wx, wy = alpha * px + beta * py + sim.tx, -beta * px + alpha * py + sim.ty
    out = np.zeros((4, 2))
    for col, (ax, ay, az) in enumerate(((math.cos(pitch), 0.0, -math.sin(pitch)), (0.0, 1.0, 0.0))):
        dz = ax * wy - ay * wx
        dwx = -ay - az * wy + wx * dz
        dwy = az * wx + ax + wy * dz
        d_alpha = float(px @ dwx + py @ dwy) / (8 * pad_radius**2)
        d_beta = float(py @ dwx - px @ dwy) / (8 * pad_radius**2)
        out[:, col] = ((alpha * d_alpha + beta * d_beta) / sim.scale, (alpha * d_beta - beta * d_alpha) / sim.scale**2, dwx.mean(), dwy.mean())
    return out


def test_tilt_sensitivity_is_its_array_form_to_the_bit():
    rng = np.random.default_rng(7)
    for _ in range(300):
        yaw = float(rng.choice([0.0, math.pi / 4, rng.uniform(-4.0, 4.0)]))  # yaw 0: the relative position's
        sim = Similarity(float(rng.uniform(0.05, 5.0)), yaw, *rng.normal(0.0, 0.5, 2), np.eye(4), 0.0)
        pitch, radius = float(rng.normal(0.0, 0.2)), float(rng.choice([0.5, rng.uniform(0.1, 2.0)]))
        assert np.array_equal(tilt_sensitivity(sim, pitch, radius), _tilt_sensitivity_one_axis_at_a_time(sim, pitch, radius))
