"""Ship motion: where the pad frame L is in the sea-fixed world frame W at any time.

W is FLU-like and fixed to the calm sea: ``z = 0`` at the mean water level,
x and y horizontal (the scenario's ship heading is measured from x). The ship surges steadily along its heading and heaves,
rolls and pitches sinusoidally about a point on the waterline below the pad,
so rolling also sways the pad sideways as on a real hull. Motion is a pure
function of time: no state, nothing random, identical on every run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimation.frames import body_to_pad, rot_z


@dataclass(frozen=True, slots=True)
class DeckPose:
    """The pad frame L in W: ``p_W = position + rotation @ p_L``; velocities of L's origin in W."""

    time_s: float
    rotation: np.ndarray  # R_WL
    position: np.ndarray  # p_WL, metres
    velocity: np.ndarray  # of the pad centre, m/s in W
    angular_velocity: np.ndarray  # rad/s in W
    roll: float
    pitch: float
    yaw: float

    def to_pad(self, point_w: np.ndarray) -> np.ndarray:
        return self.rotation.T @ (np.asarray(point_w, dtype=float) - self.position)

    def to_world(self, point_l: np.ndarray) -> np.ndarray:
        return self.position + self.rotation @ np.asarray(point_l, dtype=float)

    def point_velocity(self, point_w: np.ndarray) -> np.ndarray:
        """Velocity in W of the deck material at a world point (rigid-body motion)."""
        return self.velocity + np.cross(self.angular_velocity, np.asarray(point_w, dtype=float) - self.position)


@dataclass(frozen=True, slots=True)
class ShipMotionSpec:
    """SI parameters of :class:`ShipMotion` (the scenario's ``[ship]`` converted)."""

    surge_speed: float = 0.0
    heading: float = 0.0
    freeboard: float = 3.0
    heave_amplitude: float = 0.0
    heave_period_s: float = 8.0
    roll_amplitude: float = 0.0
    roll_period_s: float = 10.0
    pitch_amplitude: float = 0.0
    pitch_period_s: float = 7.0
    phases: tuple[float, float, float] = (0.0, math.pi / 2, math.pi / 4)


class ShipMotion:
    """Deck pose as a function of time (pure)."""

    def __init__(self, spec: ShipMotionSpec) -> None:
        self.spec = spec

    def _angles(self, t: float) -> tuple[float, float, float]:
        s = self.spec
        heave = s.heave_amplitude * math.sin(2 * math.pi * t / s.heave_period_s + s.phases[0])
        roll = s.roll_amplitude * math.sin(2 * math.pi * t / s.roll_period_s + s.phases[1])
        pitch = s.pitch_amplitude * math.sin(2 * math.pi * t / s.pitch_period_s + s.phases[2])
        return heave, roll, pitch

    def _pose(self, t: float) -> tuple[np.ndarray, np.ndarray, float, float]:
        s = self.spec
        heave, roll, pitch = self._angles(t)
        rotation = body_to_pad(roll, pitch, s.heading)
        along = rot_z(s.heading) @ np.array([s.surge_speed * t, 0.0, 0.0])
        centre = along + np.array([0.0, 0.0, heave])  # on the waterline below the pad
        position = centre + rotation @ np.array([0.0, 0.0, s.freeboard])
        return rotation, position, roll, pitch

    def pose(self, t: float) -> DeckPose:
        rotation, position, roll, pitch = self._pose(t)
        h = 1e-4  # central differences: exact enough for sinusoids, and no second code path to keep in sync
        r_plus, p_plus, _, _ = self._pose(t + h)
        r_minus, p_minus, _, _ = self._pose(t - h)
        velocity = (p_plus - p_minus) / (2 * h)
        omega_hat = (r_plus - r_minus) / (2 * h) @ rotation.T
        angular_velocity = np.array([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]])
        return DeckPose(t, rotation, position, velocity, angular_velocity, roll, pitch, self.spec.heading)
