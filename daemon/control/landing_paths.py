"""The shapes the autonomous landing's set-points follow: heights over the deck's mean level, a ramp toward a
target at a set speed, and the search's widening spiral."""

from __future__ import annotations

import math

import numpy as np

from daemon.control.guidance import Guidance, GuidanceKind
from daemon.control.pid import Setpoint
from daemon.control.settings import LandingSettings
from estimation.fused import FusedEstimate

Vector = tuple[float, float, float]


class DeckSetpoints:
    """Set-points whose heights are over the deck's *mean* level, given to the controller as pad-frame set-points
    (height over the heaving deck now): the drone holds still in the swell instead of chasing it."""

    def __init__(self) -> None:
        self._deck = (0.0, 0.0)  # the deck's heave and heave rate this tick
        self.last = np.zeros(3)  # the last set-point given, over the mean level

    def update(self, estimate: FusedEstimate | None) -> None:
        """This tick's deck (level when there is no estimate)."""
        self._deck = (0.0, 0.0) if estimate is None else (estimate.deck_heave, estimate.deck_heave_rate)

    def to(self, position: Vector, velocity: Vector = (0.0, 0.0, 0.0), local: bool = False, look: bool = False) -> Guidance:
        """``local`` and ``look`` as in :class:`Guidance`."""
        self.last = np.array(position, dtype=float)
        heave, rate = self._deck
        x, y, z = position
        vx, vy, vz = velocity
        return Guidance(GuidanceKind.SETPOINT, setpoint=Setpoint((x, y, z - heave), 0.0, (vx, vy, vz - rate)), local=local, look=look)


class SetpointRamp:
    """Moves the set-point toward a target at a given speed (no step commands: PX4-style smooth approach)."""

    def __init__(self) -> None:
        self._point: np.ndarray | None = None
        self._t: float | None = None
        self.velocity = np.zeros(3)  # the ramp's own velocity on its last step (zero once at the target)

    def reset(self) -> None:
        """The next step starts afresh from its ``start``."""
        self._point = None

    def toward(self, t: float, start: np.ndarray, target: np.ndarray, speed: float) -> np.ndarray:
        """One step toward ``target``; a ramp just reset begins at ``start``."""
        if self._point is None or self._t is None:
            self._point = np.array(start, dtype=float)
            self._t = t
        dt = max(0.0, min(t - self._t, 0.2))
        self._t = t
        offset = target - self._point
        distance = float(np.linalg.norm(offset))
        step = min(distance, speed * dt)
        direction = offset / distance if distance > 1e-9 else np.zeros(3)
        self._point = self._point + direction * step
        self.velocity = direction * speed if distance > speed * dt else np.zeros(3)
        return self._point


class Spiral:
    """An Archimedean spiral r = pitch · θ / 2π flown at constant path speed, from its centre again beyond
    ``search_max_radius``."""

    def __init__(self, settings: LandingSettings) -> None:
        self.settings = settings
        self._started: float | None = None

    def reset(self) -> None:
        """Not flying it: the next :meth:`begin` starts at the centre."""
        self._started = None

    def begin(self, t: float) -> None:
        """Fly it from ``t`` unless already flying it."""
        if self._started is None:
            self._started = t

    def restart(self, t: float) -> None:
        """Back to the centre at ``t``."""
        self._started = t

    def offset(self, t: float) -> tuple[float, float]:
        """The (x, y) offset from the centre at ``t``."""
        s = self.settings
        assert self._started is not None
        elapsed = t - self._started
        theta = math.sqrt(4.0 * math.pi * s.search_spiral_speed * elapsed / s.search_spiral_pitch) if elapsed > 0 else 0.0
        radius = s.search_spiral_pitch * theta / (2.0 * math.pi)
        if radius > s.search_max_radius:
            self._started, theta, radius = t, 0.0, 0.0
        return radius * math.cos(theta), radius * math.sin(theta)
