"""Typed messages between the navdata/vision inputs and the estimators.

The estimators in ``estimation`` are pure: they never see the driver's packet
types, only these small dataclasses, so they can be unit-tested and replayed
offline. ``daemon.core`` converts the driver's ``Navdata`` into an
:class:`InertialSample`; every estimate leaves as a :class:`FusedEstimate`
carrying its covariance and timestamp.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True)
class InertialSample:
    """What the drone's own navigation reports at time ``t`` (SI, FLU body frame).

    ``yaw`` is the drone's heading in its *own* arbitrary reference (gyro /
    magnetometer), not the pad frame: only its changes are meaningful to us.
    ``altitude`` is the ultrasound range to whatever is below (deck or sea).
    """

    t: float
    roll: float
    pitch: float
    yaw: float
    velocity: np.ndarray  # (3,) m/s, body frame FLU
    altitude: float | None = None  # m above the surface below; None when not reported
    acceleration: np.ndarray | None = None  # (3,) m/s², gravity removed, body frame

    def __post_init__(self) -> None:
        values = (self.roll, self.pitch, self.yaw, *np.asarray(self.velocity, dtype=float).reshape(3))
        if not all(math.isfinite(v) for v in values):
            raise ValueError("inertial sample has a non-finite attitude or velocity")


class EstimateSource(str, enum.Enum):
    """Where the newest information in an estimate came from."""

    NONE = "none"  # nothing yet: no vision fix has ever been seen
    VISION = "vision"  # a vision fix is recent (within the configured max age)
    DEAD_RECKONING = "dead_reckoning"  # vision lost; navdata integration since the last fix


@dataclass(frozen=True, slots=True)
class FusedEstimate:
    """The body's pose and velocity in the pad frame L, with uncertainty.

    ``covariance`` is 7×7 over (x, y, z, vx, vy, vz, yaw). ``vision_age_s`` is
    the time since the capture of the last image that produced a fix
    (``inf`` before the first one). ``deck_heave``/``deck_heave_rate`` are the
    deck's vertical offset/velocity from its mean level, when tracked, and
    ``deck_heave_period_s`` the period of its swell.
    ``ship_velocity`` (pad frame, with its 2×2 covariance) and ``ship_turn_rate``
    are the pad's motion through the water; ``over_deck`` the probability that
    the drone is over the deck (None when the estimator does not know).
    """

    t: float
    position: np.ndarray
    velocity: np.ndarray
    yaw: float
    covariance: np.ndarray
    source: EstimateSource
    vision_age_s: float
    deck_heave: float = 0.0
    deck_heave_rate: float = 0.0
    deck_heave_std: float = 0.0
    deck_heave_period_s: float = math.inf  # inf: the estimator does not model the heave
    ship_velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    ship_velocity_covariance: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    ship_turn_rate: float = 0.0
    over_deck: float | None = None
    extras: dict[str, float] = field(default_factory=dict)

    @property
    def horizontal_std(self) -> float:
        """1-σ radius of the horizontal position uncertainty (sqrt of the larger eigenvalue)."""
        block = np.asarray(self.covariance)[:2, :2]
        return float(math.sqrt(max(float(np.max(np.linalg.eigvalsh(block))), 0.0)))

    @property
    def vertical_std(self) -> float:
        return float(math.sqrt(max(float(self.covariance[2, 2]), 0.0)))

    @property
    def yaw_std(self) -> float:
        return float(math.sqrt(max(float(self.covariance[6, 6]), 0.0)))

    def as_dict(self) -> dict:
        """JSON-friendly form for the console, recorder and eval output."""
        return {
            "t": self.t,
            "position": [float(v) for v in self.position],
            "velocity": [float(v) for v in self.velocity],
            "yaw": float(self.yaw),
            "std": {
                "x": float(math.sqrt(max(self.covariance[0, 0], 0.0))),
                "y": float(math.sqrt(max(self.covariance[1, 1], 0.0))),
                "z": self.vertical_std,
                "yaw": self.yaw_std,
            },
            "source": self.source.value,
            "vision_age_s": self.vision_age_s if math.isfinite(self.vision_age_s) else None,
            "deck_heave": self.deck_heave,
            "deck_heave_rate": self.deck_heave_rate,
            "ship_velocity": [float(v) for v in self.ship_velocity],
            "ship_turn_rate": self.ship_turn_rate,
            "over_deck": self.over_deck,
        }


@dataclass(frozen=True, slots=True)
class VisionFix:
    """A vision pose of the body in the pad frame, stamped at image *capture*.

    ``covariance`` is 4×4 over (x, y, z, yaw); when ``yaw`` is None only its
    3×3 position block is used.
    """

    t: float
    position: np.ndarray
    yaw: float | None
    covariance: np.ndarray

    def __post_init__(self) -> None:
        position = np.asarray(self.position, dtype=float).reshape(3)
        cov = np.asarray(self.covariance, dtype=float)
        if not np.all(np.isfinite(position)):
            raise ValueError("vision fix position must be finite")
        if cov.shape != (4, 4) or not np.all(np.isfinite(cov)):
            raise ValueError("vision fix covariance must be a finite 4×4 matrix over (x, y, z, yaw)")
        if self.yaw is not None and not math.isfinite(self.yaw):
            raise ValueError("vision fix yaw must be finite or None")


@dataclass(frozen=True, slots=True)
class RelativeFix:
    """The pad's position relative to the body, stamped at image capture, when the frame showed no yaw.

    ``relative_body`` is the pad centre minus the body origin in the *level* body frame (x forward,
    y left, z up; z is minus the height over the pad); ``covariance`` is its 3×3 covariance.
    No yaw is needed to measure it; the filter turns it into the pad frame with its own yaw.
    """

    t: float
    relative_body: np.ndarray
    covariance: np.ndarray

    def __post_init__(self) -> None:
        rel = np.asarray(self.relative_body, dtype=float).reshape(3)
        cov = np.asarray(self.covariance, dtype=float)
        if not np.all(np.isfinite(rel)):
            raise ValueError("relative fix must be finite")
        if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
            raise ValueError("relative fix covariance must be a finite 3×3 matrix")

    @property
    def height(self) -> float:
        return float(-np.asarray(self.relative_body, dtype=float)[2])


@dataclass(frozen=True, slots=True)
class AmbiguousFix:
    """A frame whose yaw is known only modulo 180°: both full poses, stamped at image capture.

    The filter keeps the hypothesis its own yaw supports (and only when its yaw tells them apart).
    """

    t: float
    hypotheses: tuple[VisionFix, ...]

    def __post_init__(self) -> None:
        if len(self.hypotheses) < 2 or any(h.yaw is None for h in self.hypotheses):
            raise ValueError("an ambiguous fix needs two or more hypotheses, each with a yaw")


VisionObservation = VisionFix | RelativeFix | AmbiguousFix
