"""The level-plane geometry: rays rotated by the tilt, the similarity, the body pose and its Jacobian."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimation.frames import body_to_pad
from estimation.pose import (
    PoseSolveError,
    Similarity,
    body_pose,
    body_pose_with_covariance,
    fit_circle,
    from_level_plane,
    pose_jacobian,
    project_pad_points,
    solve_similarity,
    to_level_plane,
)


def test_level_plane_round_trip(camera):
    pixels = np.array([[10.0, 20.0], [320.0, 180.0], [600.5, 350.25]])
    w = to_level_plane(pixels, camera, 0.1, -0.05)
    assert np.allclose(from_level_plane(w, camera, 0.1, -0.05), pixels, atol=1e-9)


@pytest.mark.parametrize("roll, pitch, yaw", [(0.0, 0.0, 0.0), (0.15, -0.1, 2.0), (-0.17, 0.17, -2.5)])
def test_pad_points_map_by_a_similarity_whatever_the_tilt(camera, settings, roll, pitch, yaw):
    position = np.array([0.3, -0.2, 2.5])
    model = np.vstack((settings.pad.h_inner_corners, settings.pad.h_outer_corners, [settings.pad.arrow_apex]))
    pixels = project_pad_points(model, camera, position, body_to_pad(roll, pitch, yaw))
    w = to_level_plane(pixels, camera, roll, pitch)
    sim = solve_similarity(model, w, 1e-4, np.zeros((0, 2)), settings.pad.disc_radius, 1e-4)
    assert sim.rms < 1e-3
    pose = body_pose(sim.scale, sim.yaw, sim.tx, sim.ty, roll, pitch, camera)
    assert np.allclose(pose[:3], position, atol=1e-9)
    assert math.remainder(pose[3] - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_disc_rim_is_a_circle_on_the_level_plane(camera, settings):
    angles = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    rim = settings.pad.disc_radius * np.column_stack((np.cos(angles), np.sin(angles)))
    pixels = project_pad_points(rim, camera, np.array([0.2, 0.1, 3.0]), body_to_pad(0.1, 0.08, 0.7))
    params, res = fit_circle(to_level_plane(pixels, camera, 0.1, 0.08), settings.pad.disc_radius)
    assert np.abs(res).max() < 1e-12
    camera_height = 3.0 + (body_to_pad(0.1, 0.08, 0.7) @ camera.offset_vector)[2]
    assert 1.0 / params[0] == pytest.approx(camera_height, abs=1e-9)


def test_jacobian_matches_finite_differences(camera):
    sim = Similarity(0.4, 0.9, 0.05, -0.12, np.eye(4), 1.0)
    p = np.array([0.4, 0.9, 0.05, -0.12, 0.07, -0.04])
    numeric = np.zeros((4, 6))
    for k in range(6):
        q = p.copy()
        q[k] += 1e-7
        numeric[:, k] = (body_pose(*q, camera=camera) - body_pose(*p, camera=camera)) / 1e-7
    assert np.allclose(pose_jacobian(sim, 0.07, -0.04, camera), numeric, atol=1e-5)


def test_degenerate_features_are_refused():
    with pytest.raises(PoseSolveError):
        solve_similarity(np.zeros((1, 2)), np.zeros((1, 2)), 1.0, np.zeros((0, 2)), 0.39, 1.0)
    with pytest.raises(PoseSolveError):
        fit_circle(np.zeros((2, 2)), 0.39)


@pytest.mark.parametrize("position", [(0.0, 0.0, 2.5), (1.1, -0.6, 2.5), (-0.5, 1.6, 4.0)], ids=["below", "off-centre", "image-edge"])
def test_the_tilt_priors_effect_matches_levelling_with_wrong_tilts(camera, settings, position):
    """Level the same pixels with tilts drawn about the navdata's: the spread of the poses is what the covariance
    says, height included (off the image's centre a tilt error also sizes the pad wrongly)."""
    roll, pitch, yaw, sigma = 0.06, -0.04, 0.7, math.radians(0.35)
    angles = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    rim = settings.pad.disc_radius * np.column_stack((np.cos(angles), np.sin(angles)))
    model = np.vstack((rim, settings.pad.h_inner_corners, settings.pad.h_outer_corners))
    pixels = project_pad_points(model, camera, np.array(position), body_to_pad(roll, pitch, yaw))
    rng = np.random.default_rng(3)
    poses = []
    for d_roll, d_pitch in rng.normal(0.0, sigma, (2000, 2)):
        w = to_level_plane(pixels, camera, roll + d_roll, pitch + d_pitch)
        sim = solve_similarity(model, w, 1e-4, np.zeros((0, 2)), settings.pad.disc_radius, 1e-4)
        poses.append(body_pose(sim.scale, sim.yaw, sim.tx, sim.ty, roll + d_roll, pitch + d_pitch, camera))
    spread = np.std(np.array(poses), axis=0)
    exact = solve_similarity(model, to_level_plane(pixels, camera, roll, pitch), 1e-4, np.zeros((0, 2)), settings.pad.disc_radius, 1e-4)
    _, cov = body_pose_with_covariance(dataclasses.replace(exact, covariance=np.zeros((4, 4))), roll, pitch, np.eye(2) * sigma**2, camera, True, 0.0, settings.pad.disc_radius)
    assert np.sqrt(np.diag(cov)) == pytest.approx(spread, rel=0.08)
