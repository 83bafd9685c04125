"""Rendered pictures of the pad for the field-tool tests (the simulator's renderer, seeded noise)."""

from __future__ import annotations

import numpy as np

from drivers.simulator.render import Lighting, Scene, camera_pose
from estimation.camera import CameraModel
from estimation.frames import body_to_pad

# Body poses (x, y, z in the pad frame, yaw) a hovering drone might see the pad from.
HOVER_POSES: tuple[tuple[tuple[float, float, float], float], ...] = (
    ((0.10, -0.05, 1.5), 0.3),
    ((-0.20, 0.10, 2.0), -1.0),
    ((0.00, 0.00, 1.0), 2.0),
    ((0.30, 0.20, 2.5), 0.0),
    ((-0.30, 0.30, 3.0), 1.0),
    ((0.15, 0.25, 1.8), -2.5),
)
AIRLIGHT_BGR = np.array([215.0, 212.0, 205.0], np.float32)


def haze(image: np.ndarray, amount: float) -> np.ndarray:
    """Atmospheric haze / sea spray: each pixel blends towards the bright airlight (Koschmieder's model)."""
    out = image.astype(np.float32) * (1.0 - amount) + amount * AIRLIGHT_BGR
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def render_pose(scene: Scene, camera: CameraModel, pose, rng: np.random.Generator, lighting: Lighting | None = None) -> np.ndarray:
    position, yaw = pose
    return scene.render(camera, np.array(position), body_to_pad(0.0, 0.0, yaw), lighting=lighting, rng=rng)


def pixel_of(camera: CameraModel, pose, point_l: tuple[float, float]) -> tuple[int, int]:
    """Where a pad point appears (what a person clicking on it would pick)."""
    position, yaw = pose
    r_lc, centre = camera_pose(camera, np.array(position), body_to_pad(0.0, 0.0, yaw))
    p = r_lc.T @ (np.array([point_l[0], point_l[1], 0.0]) - centre)
    return int(round(camera.fx * p[0] / p[2] + camera.cx)), int(round(camera.fy * p[1] / p[2] + camera.cy))
