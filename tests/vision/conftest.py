"""Rendered frames at known poses, from the simulator's renderer (one scene per test session)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from drivers.simulator.render import Scene
from estimation.frames import body_to_pad
from estimation.pipeline import build_pipeline


@pytest.fixture(scope="session")
def scene(settings):
    return Scene.build(settings.pad)


@pytest.fixture(scope="session")
def camera(settings):
    return settings.camera("sim")


@pytest.fixture(scope="session")
def render(scene, camera):
    """``render(x, y, z, roll_deg=0, pitch_deg=0, yaw_deg=0, seed=0)`` → (BGR image, attitude in rad)."""

    def _render(x, y, z, roll_deg=0.0, pitch_deg=0.0, yaw_deg=0.0, seed=0, **kwargs):
        roll, pitch, yaw = (math.radians(a) for a in (roll_deg, pitch_deg, yaw_deg))
        image = scene.render(camera, np.array([x, y, z]), body_to_pad(roll, pitch, yaw), rng=np.random.default_rng(seed), **kwargs)
        return image, (roll, pitch)

    return _render


@pytest.fixture()
def default_pipeline(settings, camera):
    return build_pipeline("default", settings.vision, settings.pad, camera)


def _default_pipeline_with_rim_tilt(settings, camera, enabled: bool):  # noqa: ANN001, ANN202
    default = settings.vision.default
    rim_tilt = default.rim_tilt.model_copy(update={"enabled": enabled})
    vision = settings.vision.model_copy(update={"default": default.model_copy(update={"rim_tilt": rim_tilt})})
    return build_pipeline("default", vision, settings.pad, camera)


@pytest.fixture()
def navdata_tilt_pipeline(settings, camera):
    """The default pipeline levelling with the navdata's tilt alone: given the tilt exactly, the rest of its geometry
    is pinned (the rim's own reading of the tilt, when it is fused in, is as noisy as its σ says)."""
    return _default_pipeline_with_rim_tilt(settings, camera, False)


@pytest.fixture()
def rim_tilt_pipeline(settings, camera):
    """The default pipeline with the tilt read off the rim and fused with the navdata's (off by default)."""
    return _default_pipeline_with_rim_tilt(settings, camera, True)


@pytest.fixture()
def thesis_pipeline(settings, camera):
    return build_pipeline("thesis", settings.vision, settings.pad, camera)


def yaw_error_deg(estimate_rad: float, truth_deg: float) -> float:
    return math.degrees(math.remainder(estimate_rad - math.radians(truth_deg), 2 * math.pi))


def nearest_pose(estimate, yaw_deg: float):  # noqa: ANN001, ANN201
    """A full pose itself, or of an ambiguous fix's two hypotheses the one whose yaw is nearer ``yaw_deg``."""
    if estimate.kind == "pose":
        return estimate
    return min(estimate.hypotheses, key=lambda h: abs(yaw_error_deg(h.yaw, yaw_deg)))


def jpeg(image: np.ndarray, quality: int) -> np.ndarray:
    """The frame after a JPEG round trip at ``quality``: the blocks and bled colour a compressed stream carries."""
    return cv2.imdecode(cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])[1], cv2.IMREAD_COLOR)
