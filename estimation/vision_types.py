"""Typed messages the vision layer hands to the daemon, the filter and the console.

All are plain frozen dataclasses of floats, tuples and numpy arrays, so they
pickle across the vision worker process boundary unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from estimation.fused import AmbiguousFix, RelativeFix, VisionFix, VisionObservation

METHOD_NAMES: tuple[str, ...] = ("ellipse", "arrow", "corners")


class NoPadFramePosition(ValueError):
    """The estimate has no position in the pad frame (its yaw is unknown or known only modulo 180°)."""


@dataclass(frozen=True)
class PoseEstimate:
    """What one frame says about the body pose in the pad frame L (SPEC §1), camera offset applied.

    Three kinds, so nothing is claimed that the frame did not show:

    - ``"pose"``: the full pose; ``covariance`` is 4×4 over (x, y, z, yaw) in m² / rad².
    - ``"ambiguous"``: the yaw is known only modulo 180° (the H without the arrow). ``x``, ``y`` and
      ``yaw`` are None; ``hypotheses`` holds both full poses, each with its own covariance.
    - ``"relative"``: the disc without any yaw. ``x``, ``y`` and ``yaw`` are None; only the pad's
      position relative to the body in the level body frame is known.

    ``relative_position_body`` (every kind from the default pipeline) is the pad centre minus the
    body origin in the level body frame (x forward, y left, z up; so its z is minus the height),
    with its 3×3 ``relative_covariance``: it needs no yaw. For the yaw-free kinds the x, y rows of
    ``covariance`` carry that horizontal block and its yaw entry the variance of an unknown angle.
    ``methods`` names every feature family that went into the estimate.
    """

    timestamp: float
    x: float | None
    y: float | None
    z: float
    yaw: float | None
    covariance: np.ndarray
    methods: tuple[str, ...]
    residual_px: float = 0.0  # RMS image residual of the features used (px)
    relative_position_body: np.ndarray | None = None
    relative_covariance: np.ndarray | None = None
    hypotheses: tuple["PoseEstimate", ...] = ()

    @property
    def kind(self) -> str:
        if self.x is not None and self.y is not None:
            return "pose"
        return "ambiguous" if self.hypotheses else "relative"

    @property
    def ambiguous(self) -> bool:
        return bool(self.hypotheses)

    @property
    def position(self) -> np.ndarray:
        """(x, y, z) in the pad frame; raises :class:`NoPadFramePosition` for the yaw-free kinds."""
        if self.x is None or self.y is None:
            raise NoPadFramePosition(f"a {self.kind} estimate has no pad-frame x, y")
        return np.array([self.x, self.y, self.z])

    @property
    def std(self) -> np.ndarray:
        """Standard deviations of (x, y, z, yaw)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def summary(self, decimals: int = 3) -> str:
        """One line for an image overlay: the pose, or what the frame showed instead of it."""
        if self.kind == "pose":
            yaw = "–" if self.yaw is None else f"{np.degrees(self.yaw):+.1f}°"
            return f"x {self.x:+.{decimals}f} y {self.y:+.{decimals}f} z {self.z:.{decimals}f} m  yaw {yaw}"
        rel = np.asarray(self.relative_position_body, dtype=float) if self.relative_position_body is not None else np.full(3, np.nan)
        where = f"pad {rel[0]:+.{decimals}f} fwd {rel[1]:+.{decimals}f} left, z {self.z:.{decimals}f} m"
        return f"AMBIGUOUS yaw mod 180°: {where}" if self.ambiguous else f"no yaw: {where}"

    def observation(self, capture_t: float) -> VisionObservation:
        """The filter's message for this estimate at its capture time (raises ValueError when not finite)."""
        if self.hypotheses:
            return AmbiguousFix(capture_t, tuple(h.observation(capture_t) for h in self.hypotheses))  # type: ignore[misc]
        if self.x is None or self.y is None:
            if self.relative_position_body is None or self.relative_covariance is None:
                raise ValueError("a relative estimate needs relative_position_body and its covariance")
            return RelativeFix(capture_t, np.asarray(self.relative_position_body, dtype=float), np.asarray(self.relative_covariance, dtype=float))
        return VisionFix(t=capture_t, position=self.position, yaw=self.yaw, covariance=np.asarray(self.covariance, dtype=float)[:4, :4])

    def to_json(self) -> dict:
        """Edge representation: metres and degrees (``*_deg``); null where the frame did not show a value."""
        std = self.std
        known_xy = self.x is not None
        out = {
            "kind": self.kind,
            "x": self.x,
            "y": self.y,
            "z": self.z,
            "yaw_deg": None if self.yaw is None else float(np.degrees(self.yaw)),
            "std": {
                "x": float(std[0]) if known_xy else None,
                "y": float(std[1]) if known_xy else None,
                "z": float(std[2]),
                "yaw_deg": float(np.degrees(std[3])) if self.yaw is not None else None,
            },
            "methods": list(self.methods),
            "residual_px": self.residual_px,
            "ambiguous": self.ambiguous,
            "hypotheses": [h.to_json() for h in self.hypotheses],
            "relative_position_body": None,
        }
        if self.relative_position_body is not None:
            rel = np.asarray(self.relative_position_body, dtype=float)
            rel_std = np.sqrt(np.clip(np.diag(np.asarray(self.relative_covariance, dtype=float)), 0.0, None))
            out["relative_position_body"] = {
                "x": float(rel[0]), "y": float(rel[1]), "z": float(rel[2]),
                "std": {"x": float(rel_std[0]), "y": float(rel_std[1]), "z": float(rel_std[2])},
            }
        return out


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
