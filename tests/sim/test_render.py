"""The simulator's camera draws the pad exactly where the pinhole model of SPEC §3 puts it."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from drivers.simulator.render import CameraEffects, Lighting, MipTexture, Occluder, PlanePose, Scene, SeaSpec, camera_pose, render_textured_plane
from estimation.camera import CameraModel
from estimation.frames import body_to_pad


@pytest.fixture(scope="module")
def scene(settings) -> Scene:
    return Scene.build(settings.pad)


def project(camera: CameraModel, points_l: np.ndarray, body: np.ndarray, r_lb: np.ndarray) -> np.ndarray:
    """Pixel coordinates of pad-frame points, by OpenCV's own projection."""
    r_lc, centre = camera_pose(camera, body, r_lb)
    points = np.column_stack((points_l, np.zeros(len(points_l)))) if points_l.shape[1] == 2 else points_l
    in_camera = (points - centre) @ r_lc
    pixels, _ = cv2.projectPoints(in_camera, np.zeros(3), np.zeros(3), camera.matrix, camera.dist_coeffs)
    return pixels.reshape(-1, 2)


def bilinear(gray: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return cv2.remap(gray, x.astype(np.float32).reshape(-1, 1), y.astype(np.float32).reshape(-1, 1), cv2.INTER_LINEAR).ravel()


def edge_offsets(gray: np.ndarray, camera, body, r_lb, edge_points_l: np.ndarray, inward_l: np.ndarray) -> np.ndarray:
    """For points on a white/green edge, how far (px) the rendered 50 % crossing lies from the projected edge."""
    offsets = []
    for point, inward in zip(edge_points_l, inward_l):
        a, b = project(camera, np.array([point - 0.01 * inward, point + 0.01 * inward]), body, r_lb)
        direction = (b - a) / np.linalg.norm(b - a)
        centre = project(camera, point[None], body, r_lb)[0]
        ts = np.linspace(-4.0, 4.0, 161)
        profile = bilinear(gray, centre[0] + ts * direction[0], centre[1] + ts * direction[1])
        low, high = profile[0], profile[-1]
        assert high - low > 100, "edge not found where the model puts it"
        level = (low + high) / 2
        i = int(np.argmax(profile >= level))
        t = ts[i - 1] + (level - profile[i - 1]) / (profile[i] - profile[i - 1]) * (ts[i] - ts[i - 1])
        offsets.append(t)
    return np.array(offsets)


POSES = [
    pytest.param(np.array([0.0, 0.0, 1.0]), (0.0, 0.0, 0.0), id="level-1m"),
    pytest.param(np.array([-0.13, -0.03, 0.7]), (0.12, -0.08, 0.6), id="tilted-0.7m"),
    pytest.param(np.array([-0.25, 0.04, 2.0]), (-0.15, 0.10, -2.0), id="tilted-2m"),
    pytest.param(np.array([-0.15, 0.0, 0.35]), (0.0, 0.0, 0.0), id="close-0.35m"),
]


@pytest.mark.parametrize("body, attitude", POSES)
def test_h_edges_are_where_the_pinhole_model_puts_them(scene, settings, body, attitude):
    camera = settings.camera("sim")
    r_lb = body_to_pad(*attitude)
    gray = cv2.cvtColor(scene.render(camera, body, r_lb), cv2.COLOR_BGR2GRAY).astype(np.float32)
    pad = settings.pad
    # Points along the outer long edges of both legs (x across the leg's length, y on its outer side).
    xs = np.linspace(-0.8, 0.8, 7) * pad.h_leg_length_x / 2
    y_outer = pad.h_leg_offset_y + pad.h_leg_width_y / 2
    points = np.array([[x, s * y_outer] for s in (1, -1) for x in xs])
    inward = np.array([[0.0, -s] for s in (1, -1) for _ in xs])
    offsets = edge_offsets(gray, camera, body, r_lb, points, inward)
    assert np.abs(offsets).max() < 0.25, offsets


@pytest.mark.parametrize("body, attitude", POSES[:3])
def test_h_inner_corners_and_arrow_apex_found_at_projection(scene, settings, body, attitude):
    camera = settings.camera("sim")
    r_lb = body_to_pad(*attitude)
    image = scene.render(camera, body, r_lb)
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    expected = project(camera, settings.pad.h_inner_corners, body, r_lb)
    start = (expected + np.array([1.5, -1.5])).astype(np.float32).reshape(-1, 1, 2)
    found = cv2.cornerSubPix(gray, start, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)).reshape(-1, 2)
    assert np.linalg.norm(found - expected, axis=1).max() < 0.35
    # The arrow: orange just inside the apex, green just beyond it.
    apex, base_l, base_r = settings.pad.arrow_triangle
    inside_l = apex + 0.4 * ((base_l + base_r) / 2 - apex)
    outside_l = apex + np.array([0.012, 0.0])
    inside, outside = project(camera, np.array([inside_l, outside_l]), body, r_lb)
    orange = np.array(settings.pad.colours.orange.to_bgr())
    green = np.array(settings.pad.colours.green.to_bgr())
    assert np.abs(image[int(round(inside[1])), int(round(inside[0]))].astype(int) - orange).max() < 12
    assert np.abs(image[int(round(outside[1])), int(round(outside[0]))].astype(int) - green).max() < 12


def test_distorted_camera_follows_opencv_projection(scene, settings):
    base = settings.camera("sim")
    camera = base.model_copy(update={"distortion": (-0.28, 0.09, 0.001, -0.0005, 0.0)})
    body, r_lb = np.array([-0.12, 0.05, 0.8]), body_to_pad(0.05, -0.04, 0.3)
    gray = cv2.cvtColor(scene.render(camera, body, r_lb), cv2.COLOR_BGR2GRAY).astype(np.float32)
    pad = settings.pad
    y_outer = pad.h_leg_offset_y + pad.h_leg_width_y / 2
    xs = np.linspace(-0.8, 0.8, 5) * pad.h_leg_length_x / 2
    points = np.array([[x, s * y_outer] for s in (1, -1) for x in xs])
    inward = np.array([[0.0, -s] for s in (1, -1) for _ in xs])
    assert np.abs(edge_offsets(gray, camera, body, r_lb, points, inward)).max() < 0.3


def test_textured_plane_helper_renders_a_chessboard_at_its_projected_corners(settings):
    """The general helper a calibration needs: any texture on any plane."""
    camera = settings.camera("sim").model_copy(update={"distortion": (0.1, -0.05, 0.0, 0.0)})
    square, n, texel = 0.05, 8, 0.0005
    side = int(square * n / texel)
    ij = np.arange(side) // int(round(square / texel))
    board = (((ij[:, None] + ij[None, :]) % 2) * 255).astype(np.uint8)
    board = cv2.cvtColor(board, cv2.COLOR_GRAY2BGR)
    mip = MipTexture.build(board, texel, (texel / 2, texel / 2))
    plane = PlanePose(body_to_pad(0.3, -0.2, 0.1), np.array([-0.2, -0.2, 0.0]))
    body, r_lb = np.array([-0.15, 0.0, 0.9]), np.eye(3)
    r_lc, centre = camera_pose(camera, body, r_lb)
    image = np.full((camera.height, camera.width, 3), 128, np.uint8)
    level = mip.level_for(0.9 / camera.fx)  # texels just finer than a pixel: no aliasing, no blur
    assert level == 2
    render_textured_plane(image, mip.levels[level], mip.texel_to_plane(level), plane, camera, r_lc, centre)
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    grid = np.array([[i * square, j * square, 0.0] for j in range(1, n) for i in range(1, n)])
    expected = project(camera, plane.origin + grid @ plane.rotation.T, body, r_lb)
    inside = (expected[:, 0] > 8) & (expected[:, 0] < camera.width - 8) & (expected[:, 1] > 8) & (expected[:, 1] < camera.height - 8)
    assert inside.sum() >= 20
    expected = expected[inside]
    found = cv2.cornerSubPix(gray, (expected + 1.0).astype(np.float32).reshape(-1, 1, 2), (5, 5), (-1, -1),
                             (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)).reshape(-1, 2)
    assert np.linalg.norm(found - expected, axis=1).max() < 0.2


@pytest.mark.parametrize("height", [0.3, 1.0, 3.0, 5.0, 10.0])
def test_pad_visible_and_not_aliased_from_0_3_to_10_m(scene, settings, height):
    camera = settings.camera("sim")
    body = np.array([-camera.offset[0], 0.0, height])
    image = scene.render(camera, body, np.eye(3))
    centre = project(camera, np.zeros((1, 2)), body, np.eye(3))[0]
    # The centre of the H is white from every height; the disc's green fills the area around it.
    assert image[int(round(centre[1])), int(round(centre[0]))].min() > 235
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    green = cv2.inRange(hsv, (55, 200, 80), (65, 255, 120)) > 0
    expected_px = math.pi * settings.pad.disc_radius**2 * (camera.fx / (height + camera.offset[2])) ** 2
    visible = min(expected_px, camera.width * camera.height)
    assert green.sum() > 0.3 * visible  # no aliasing speckle eating the disc, at any level
    # Neighbouring frames from slightly different heights are consistent (mip levels switch without jumps).
    other = scene.render(camera, body + np.array([0, 0, 0.01 * height]), np.eye(3))
    assert np.abs(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(int).mean() - cv2.cvtColor(other, cv2.COLOR_BGR2GRAY).astype(int).mean()) < 8


def test_effects_change_the_image_reproducibly(scene, settings):
    camera = settings.camera("sim")
    body = np.array([0.0, 0.0, 1.5])
    plain = scene.render(camera, body, np.eye(3))
    noisy_a = scene.render(camera, body, np.eye(3), rng=np.random.default_rng(3))
    noisy_b = scene.render(camera, body, np.eye(3), rng=np.random.default_rng(3))
    assert np.array_equal(noisy_a, noisy_b)
    assert 0.5 < np.abs(noisy_a.astype(int) - plain.astype(int)).mean() < 4
    dim = scene.render(camera, body, np.eye(3), lighting=Lighting(sun_elevation_rad=math.radians(10), exposure=0.8))
    assert dim.mean() < 0.75 * plain.mean()
    warm = scene.render(camera, body, np.eye(3), lighting=Lighting(tint_bgr=(0.7, 0.95, 1.1)))
    assert warm[..., 0].mean() == pytest.approx(0.7 * plain[..., 0].mean(), rel=0.02)
    assert warm[..., 2].mean() > plain[..., 2].mean()
    glare = scene.render(camera, body, np.eye(3), lighting=Lighting(sun_elevation_rad=math.radians(80), glare=120.0))
    assert glare.astype(int).sum() > plain.astype(int).sum()
    blurred = scene.render(camera, body, np.eye(3), effects=CameraEffects(noise_sigma=0.0, blur_px=(12.0, 0.0)))
    gx = lambda img: np.abs(np.diff(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(int), axis=1)).mean()
    assert gx(blurred) < 0.7 * gx(plain)
    covered = scene.render(camera, body, np.eye(3), occluders=[Occluder(((-0.2, -0.2), (0.2, -0.2), (0.2, 0.2), (-0.2, 0.2)))])
    centre = project(camera, np.zeros((1, 2)), body, np.eye(3))[0].round().astype(int)
    assert covered[centre[1], centre[0]].max() < 60


def test_noise_of_many_strengths_keeps_a_bounded_cache_and_draws_the_same(settings):
    """The calibration study draws a noise σ per frame: a bank kept for every σ grew one process to 7 GB.
    Only a few are kept, and one dropped and drawn again is the same noise."""
    scene = Scene.build(settings.pad)
    camera = settings.camera("sim")
    body = np.array([0.0, 0.0, 2.0])
    first = scene.render(camera, body, np.eye(3), effects=CameraEffects(noise_sigma=1.5), rng=np.random.default_rng(3))
    for sigma in np.linspace(2.0, 4.0, 12):
        scene.render(camera, body, np.eye(3), effects=CameraEffects(noise_sigma=float(sigma)), rng=np.random.default_rng(0))
    assert len(scene._noise_cache) <= 4
    again = scene.render(camera, body, np.eye(3), effects=CameraEffects(noise_sigma=1.5), rng=np.random.default_rng(3))
    assert np.array_equal(first, again)


def test_sea_moves_and_ship_tilt_moves_the_sea(scene, settings):
    camera = settings.camera("sim")
    body = np.array([0.0, 0.0, 9.0])
    a = scene.render(camera, body, np.eye(3), time_s=0.0)
    b = scene.render(camera, body, np.eye(3), time_s=2.0)
    corner = (slice(0, 60), slice(0, 60))  # beyond the deck's side: sea
    assert np.abs(a[corner].astype(int) - b[corner].astype(int)).mean() > 1.0
    tilted = PlanePose(body_to_pad(0.1, 0.0, 0.0), np.array([0.0, 0.0, -3.0]))
    c = scene.render(camera, body, np.eye(3), sea_plane=tilted)
    assert np.abs(a[corner].astype(int) - c[corner].astype(int)).mean() > 1.0


def test_a_scene_under_another_sea_draws_what_a_new_scene_would_and_shares_the_deck(scene, settings):
    # A study draws the sea per run: only its texture is new, the rest (built in about a second) is shared.
    camera = settings.camera("sim")
    rough = SeaSpec(wave_contrast=45.0, drift_velocity=(1.0, -0.4))
    shared = scene.with_sea(rough)
    assert shared.pad_mip is scene.pad_mip and shared.deck_mip is scene.deck_mip and shared.sea == rough
    assert scene.with_sea(scene.sea) is scene
    body, r_lb = np.array([1.0, 6.0, 9.0]), body_to_pad(0.1, -0.05, 0.4)  # the deck's side in view: sea, deck and pad
    kwargs = {"time_s": 3.0, "rng": None}
    expected = Scene.build(settings.pad, sea=rough).render(camera, body, r_lb, **kwargs)
    assert np.array_equal(shared.render(camera, body, r_lb, **kwargs), expected)
    assert not np.array_equal(scene.render(camera, body, r_lb, **kwargs), expected)  # the sea does show


def test_camera_below_the_deck_sees_only_sea(scene, settings):
    camera = settings.camera("sim")
    image = scene.render(camera, np.array([12.0, 0.0, -2.5]), np.eye(3))  # floating beside the ship
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    assert cv2.inRange(hsv, (55, 200, 80), (65, 255, 120)).sum() == 0  # no pad drawn through the hull
