"""Build the configured vision pipeline inside the worker process.

The factory is a small frozen dataclass of pydantic settings, so it pickles
into a spawned worker; the pipeline itself (OpenCV state, adaptive colour
boxes) is only ever created on the worker's side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimation.camera import CameraModel
from estimation.geometry import PadGeometry
from estimation.vision_settings import VisionSettings

PIPELINES: tuple[str, ...] = ("default", "thesis")


@dataclass(frozen=True)
class PipelineFactory:
    pipeline: str
    profile: str
    vision: VisionSettings
    pad: PadGeometry
    camera: CameraModel

    def __call__(self) -> "AnnotatedPipeline":
        from estimation.pipeline import build_pipeline

        return AnnotatedPipeline(build_pipeline(self.pipeline, self.vision, self.pad, self.camera, self.profile))


def pipeline_factory(settings, pipeline: str | None = None, profile: str | None = None, vision: VisionSettings | None = None) -> PipelineFactory:  # noqa: ANN001, E501 - daemon.settings.Settings
    """The factory for the configured (or the named) pipeline and colour profile; ``vision`` replaces ``[vision]``
    (the run-time profile registry's copy, holding profiles saved since start)."""
    vision = vision or settings.vision
    return PipelineFactory(pipeline or vision.pipeline, profile or vision.profile, vision, settings.pad, settings.camera(vision.camera))


class AnnotatedPipeline:
    """The estimation pipeline plus the console's drawing of what it found."""

    def __init__(self, pipeline) -> None:  # noqa: ANN001 - ThesisPipeline | DefaultPipeline
        self.pipeline = pipeline

    def process(self, image: np.ndarray, attitude: tuple[float, float] | None, timestamp: float):
        return self.pipeline.process(image, attitude, timestamp)

    def annotate(self, image: np.ndarray, result) -> np.ndarray:  # noqa: ANN001 - VisionResult
        try:
            from estimation.annotate import annotate
        except ImportError:
            return _draw_features(image, result)
        return annotate(image, result)


def _draw_features(image: np.ndarray, result) -> np.ndarray:  # noqa: ANN001
    """Minimal overlay (edge points, corners, centres) when the vision layer offers no annotator."""
    import cv2

    shown = image.copy()
    if result is None:
        return shown
    features = result.features
    for u, v in np.asarray(features.edge_points, dtype=float).reshape(-1, 2)[::4]:
        cv2.circle(shown, (int(u), int(v)), 1, (0, 255, 255), -1)
    for u, v in np.asarray(features.corner_points, dtype=float).reshape(-1, 2):
        cv2.circle(shown, (int(u), int(v)), 3, (255, 0, 255), 1)
    for centre, colour in ((features.ellipse_centre, (0, 0, 255)), (features.arrow_centre, (255, 0, 0)), (features.corners_centre, (0, 255, 0)), (features.fused_centre, (255, 255, 255))):
        if centre is not None:
            cv2.drawMarker(shown, (int(centre[0]), int(centre[1])), colour, cv2.MARKER_CROSS, 12, 2)
    if result.estimate is not None:
        e = result.estimate
        cv2.putText(shown, e.summary(2), (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    elif result.note:
        cv2.putText(shown, result.note[:60], (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 1, cv2.LINE_AA)
    return shown
