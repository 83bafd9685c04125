"""Chessboards seen by a known camera (with lens distortion), rendered by the simulator's plane renderer.

The poses sweep the board over a 3×3 grid of the image and tilt it up to
±35°, as a person calibrating by hand would; noise is added from a seeded rng.
"""

from __future__ import annotations

import math

import numpy as np

from drivers.simulator.render import PlanePose, render_textured_plane
from estimation.calibration import BoardSpec
from estimation.camera import CameraModel
from estimation.frames import rot_x, rot_y, rot_z

TEXEL_M = 0.001  # board texture resolution, about one pixel's footprint at 0.4 m


def board_texture(board: BoardSpec, border_squares: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """BGR texture of the board with a white border, and its texel → board-plane (metres) homography.

    Board plane coordinates put inner corner (0, 0) at the origin, as
    :meth:`BoardSpec.object_points` does.
    """
    squares_x, squares_y = board.columns + 1, board.rows + 1
    s = board.square_size
    per_square = int(round(s / TEXEL_M))
    border = int(round(border_squares * per_square))
    w = squares_x * per_square + 2 * border
    h = squares_y * per_square + 2 * border
    tex = np.full((h, w), 255, np.uint8)
    for j in range(squares_y):
        for i in range(squares_x):
            if (i + j) % 2 == 0:
                tex[border + j * per_square: border + (j + 1) * per_square, border + i * per_square: border + (i + 1) * per_square] = 0
    texel = s / per_square
    # Texel centre (u, v) → plane (a, b): inner corner 0 sits one square in from the pattern's corner.
    origin = -(border + per_square) * texel + 0.5 * texel
    texel_to_plane = np.array([[texel, 0.0, origin], [0.0, texel, origin], [0.0, 0.0, 1.0]])
    return np.dstack([tex] * 3), texel_to_plane


def calibration_poses(board: BoardSpec, camera: CameraModel, count: int = 15, seed: int = 3) -> list[PlanePose]:
    """Board poses in the camera frame (camera at the origin looking along +z) covering the image."""
    rng = np.random.default_rng(seed)
    centre_board = np.array([(board.columns - 1) * board.square_size / 2, (board.rows - 1) * board.square_size / 2, 0.0])
    poses: list[PlanePose] = []
    cells = [(u, v) for v in (0.3, 0.5, 0.7) for u in (0.25, 0.5, 0.75)]
    outline = _outline(board)
    while len(poses) < count:
        u_frac, v_frac = cells[len(poses) % len(cells)]
        depth = rng.uniform(0.34, 0.46)
        tilt_x = math.radians(rng.uniform(-35, 35))
        tilt_y = math.radians(rng.uniform(-35, 35))
        spin = math.radians(rng.uniform(-15, 15))
        rotation = rot_z(spin) @ rot_x(tilt_x) @ rot_y(tilt_y)
        # Board centre on the ray through the chosen image point.
        ray = np.array([(u_frac * camera.width - camera.cx) / camera.fx, (v_frac * camera.height - camera.cy) / camera.fy, 1.0])
        pose = PlanePose(rotation, ray * depth - rotation @ centre_board)
        if _fully_visible(outline, pose, camera):
            poses.append(pose)
    return poses


def _outline(board: BoardSpec) -> np.ndarray:
    """The printed board's outer corners (pattern plus one square of white border) on its plane."""
    s = board.square_size
    lo, hx, hy = -2 * s, (board.columns + 1) * s, (board.rows + 1) * s
    return np.array([[lo, lo, 0.0], [hx, lo, 0.0], [hx, hy, 0.0], [lo, hy, 0.0]])


def _fully_visible(outline: np.ndarray, pose: PlanePose, camera: CameraModel, margin_px: float = 4.0) -> bool:
    import cv2

    world = (pose.rotation @ outline.T).T + pose.origin
    if np.any(world[:, 2] <= 0.05):
        return False
    projected, _ = cv2.projectPoints(world, np.zeros(3), np.zeros(3), camera.matrix, camera.dist_coeffs)
    p = projected.reshape(-1, 2)
    return bool(np.all(p >= margin_px) and np.all(p[:, 0] <= camera.width - margin_px) and np.all(p[:, 1] <= camera.height - margin_px))


def render_board(board: BoardSpec, camera: CameraModel, pose: PlanePose, rng: np.random.Generator | None = None,
                 background: int = 128, noise_sigma: float = 1.0) -> np.ndarray:
    texture, texel_to_plane = board_texture(board)
    image = np.full((camera.height, camera.width, 3), background, np.uint8)
    render_textured_plane(image, texture, texel_to_plane, pose, camera, np.eye(3), np.zeros(3))
    if rng is not None and noise_sigma > 0:
        noisy = image.astype(np.float32) + rng.normal(0.0, noise_sigma, image.shape).astype(np.float32)
        image = np.clip(np.round(noisy), 0, 255).astype(np.uint8)
    return image


def true_corners(board: BoardSpec, camera: CameraModel, pose: PlanePose) -> np.ndarray:
    """Where the lens puts each inner corner (exact, through cv2.projectPoints)."""
    import cv2

    points = board.object_points().astype(np.float64)
    world = (pose.rotation @ points.T).T + pose.origin
    projected, _ = cv2.projectPoints(world, np.zeros(3), np.zeros(3), camera.matrix, camera.dist_coeffs)
    return projected.reshape(-1, 2)
