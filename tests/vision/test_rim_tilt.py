"""The tilt read off the rim's shape: exact on exact points, fused only where it agrees, and only off a sharp rim."""

from __future__ import annotations

import math

import numpy as np

from drivers.simulator.render import CameraEffects
from estimation.frames import body_to_pad
from estimation.pose import project_pad_points
from estimation.rim_tilt import TiltMeasurement, fuse_tilt, measure_tilt
from tests.vision.conftest import jpeg


def _rim_pixels(camera, pad_radius, position, roll, pitch, yaw=0.4):
    angles = np.linspace(0.0, 2 * np.pi, 240, endpoint=False)
    rim = pad_radius * np.column_stack((np.cos(angles), np.sin(angles)))
    return project_pad_points(rim, camera, np.asarray(position, float), body_to_pad(roll, pitch, yaw))


def test_exact_rim_points_give_back_the_tilt_error(settings, camera):
    """2 m up, the pad off the image's centre, the navdata's tilt 0.5° and -0.4° off: the fit finds both."""
    r = settings.pad.disc_radius
    roll, pitch = math.radians(3.0), math.radians(-2.0)
    pixels = _rim_pixels(camera, r, (0.5, -0.3, 2.0), roll, pitch)
    wrong_roll, wrong_pitch = roll + math.radians(0.5), pitch - math.radians(0.4)
    from estimation.pose import fit_circle, to_level_plane

    start, _ = fit_circle(to_level_plane(pixels, camera, wrong_roll, wrong_pitch), r)
    measured = measure_tilt(pixels, camera, wrong_roll, wrong_pitch, start, r, settings.vision.default.edge_sigma_px, settings.vision.default.rim_tilt)
    assert measured is not None
    assert np.allclose(np.degrees(measured.correction), [-0.5, 0.4], atol=0.01)
    assert measured.rms_px < 0.01
    # 0.15 px per point over 240 points: a few hundredths of a degree at this height and place.
    assert np.all(np.degrees(np.sqrt(np.diag(measured.covariance))) < 0.1)


def test_points_a_rope_moves_off_the_rim_are_dropped_from_the_tilt(settings, camera):
    """Twelve neighbouring points of the exact rim 1.5 px outward (a rope's edge across it): left in, they bend the
    fit as a tilt would; dropped, the tilt error is found again."""
    from estimation.pose import fit_circle, to_level_plane

    r = settings.pad.disc_radius
    roll, pitch = math.radians(-2.0), math.radians(4.0)
    pixels = _rim_pixels(camera, r, (-0.4, 0.5, 1.8), roll, pitch)
    centre = pixels.mean(axis=0)
    out = (pixels[30:42] - centre) / np.linalg.norm(pixels[30:42] - centre, axis=1)[:, None]
    pixels[30:42] += 1.5 * out
    wrong_roll, wrong_pitch = roll - math.radians(0.4), pitch + math.radians(0.3)
    start, _ = fit_circle(to_level_plane(pixels, camera, wrong_roll, wrong_pitch), r)
    tilt = settings.vision.default.rim_tilt
    kept_in = measure_tilt(pixels, camera, wrong_roll, wrong_pitch, start, r, settings.vision.default.edge_sigma_px, tilt.model_copy(update={"outlier_mad": 1e3, "outlier_min_px": 1e3}))
    dropped = measure_tilt(pixels, camera, wrong_roll, wrong_pitch, start, r, settings.vision.default.edge_sigma_px, tilt)
    assert np.abs(np.degrees(kept_in.correction) - [0.4, -0.3]).max() > 0.05
    assert np.allclose(np.degrees(dropped.correction), [0.4, -0.3], atol=0.01)


def test_a_rim_tilt_that_disagrees_with_the_navdata_is_not_fused():
    navdata_sigma = math.radians(0.32)
    agreeing = TiltMeasurement(np.radians([0.3, -0.2]), np.eye(2) * math.radians(0.1) ** 2, 0.1)
    fix = fuse_tilt(agreeing, 0.1, -0.05, navdata_sigma, math.radians(0.1), 9.21)
    assert fix is not None
    # Between the two, nearer the sharper rim, and known better than either.
    assert 0.1 < fix.roll < 0.1 + math.radians(0.3) and fix.roll - 0.1 > math.radians(0.15)
    assert np.all(np.diag(fix.covariance) < 2 * math.radians(0.1) ** 2)
    disagreeing = TiltMeasurement(np.radians([3.0, 0.0]), np.eye(2) * math.radians(0.1) ** 2, 0.1)
    assert fuse_tilt(disagreeing, 0.1, -0.05, navdata_sigma, math.radians(0.1), 9.21) is None


def test_a_sharp_rim_corrects_the_navdatas_tilt_error(render, rim_tilt_pipeline, navdata_tilt_pipeline):
    """2.2 m up, the pad off-centre, JPEG, the navdata 0.6° and -0.5° off (2.5 cm on the deck): the rim's reading
    of the tilt takes most of that error out, and the σ it claims still covers what is left."""
    x, y, z = 0.6, -0.45, 2.2
    image, (roll, pitch) = render(x, y, z, 4.0, -3.0, yaw_deg=25.0, seed=21)
    navdata = (roll + math.radians(0.6), pitch - math.radians(0.5))
    fused = rim_tilt_pipeline.process(jpeg(image, 85), navdata, 0.0).estimate
    alone = navdata_tilt_pipeline.process(jpeg(image, 85), navdata, 0.0).estimate
    err_fused, err_alone = math.hypot(fused.x - x, fused.y - y), math.hypot(alone.x - x, alone.y - y)
    assert err_alone > 0.015
    assert err_fused < 0.3 * err_alone, (err_fused, err_alone)
    assert abs(fused.x - x) < 3 * fused.std[0] and abs(fused.y - y) < 3 * fused.std[1]
    assert np.all(fused.std[:2] < 0.7 * alone.std[:2])


def test_a_blurred_rim_leaves_the_tilt_to_the_navdata(render, rim_tilt_pipeline, navdata_tilt_pipeline):
    """Motion blur drags the rim's points along it and shears the circle as a tilt would: its shape is not read."""
    image, (roll, pitch) = render(0.6, -0.45, 2.2, 4.0, -3.0, yaw_deg=25.0, seed=22, effects=CameraEffects(blur_px=(7.0, 2.0)))
    navdata = (roll + math.radians(0.6), pitch - math.radians(0.5))
    fused = rim_tilt_pipeline.process(image, navdata, 0.0).estimate
    alone = navdata_tilt_pipeline.process(image, navdata, 0.0).estimate
    assert fused is not None and alone is not None
    assert (fused.x, fused.y, fused.z) == (alone.x, alone.y, alone.z)
    assert np.array_equal(fused.covariance, alone.covariance)
