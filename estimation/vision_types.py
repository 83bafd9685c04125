"""Typed messages the vision layer hands to the daemon, the filter and the console.

All are plain frozen dataclasses of floats, tuples and numpy arrays, so they
pickle across the vision worker process boundary unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

METHOD_NAMES: tuple[str, ...] = ("ellipse", "arrow", "corners")


@dataclass(frozen=True)
class PoseEstimate:
    """The body pose in the pad frame L (SPEC §1), camera offset applied.

    ``covariance`` is 4×4 over (x, y, z, yaw) in m² / rad²; when ``yaw`` is
    None (not observable in this frame) the yaw row/column carries the
    variance of the yaw that was assumed for the camera-offset correction.
    ``methods`` names every feature family that went into the estimate.
    """

    timestamp: float
    x: float
    y: float
    z: float
    yaw: float | None
    covariance: np.ndarray
    methods: tuple[str, ...]
    residual_px: float = 0.0  # RMS image residual of the features used (px)

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z])

    @property
    def std(self) -> np.ndarray:
        """Standard deviations of (x, y, z, yaw)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def to_json(self) -> dict:
        """Edge representation: metres and degrees (``*_deg``)."""
        std = self.std
        return {
            "x": self.x,
            "y": self.y,
            "z": self.z,
            "yaw_deg": None if self.yaw is None else float(np.degrees(self.yaw)),
            "std": {"x": float(std[0]), "y": float(std[1]), "z": float(std[2]), "yaw_deg": float(np.degrees(std[3]))},
            "methods": list(self.methods),
            "residual_px": self.residual_px,
        }


@dataclass(frozen=True)
class Features:
    """What was found in the image, in pixels, for the annotation of the console (thesis Fig. 5.1)."""

    edge_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    ellipse_centre: tuple[float, float] | None = None
    arrow_centre: tuple[float, float] | None = None
    arrow_tip: tuple[float, float] | None = None
    corner_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    corners_centre: tuple[float, float] | None = None
    corners_axis: tuple[float, float] | None = None  # image direction of +x_L from corners_centre, px
    fused_centre: tuple[float, float] | None = None
    fused_axis: tuple[float, float] | None = None


@dataclass(frozen=True)
class VisionResult:
    """One frame's answer: the chosen/fused estimate (or None), every method's own, and the features."""

    estimate: PoseEstimate | None
    per_method: dict[str, PoseEstimate | None]
    features: Features
    pipeline: str
    method: str | None  # name of the chosen method (thesis) or "fused" (default)
    note: str = ""  # why nothing was reported, when estimate is None
