"""Ship motion: where the pad frame L is in the sea-fixed world frame W at any time.

W is FLU-like and fixed to the calm sea: ``z = 0`` at the mean water level,
x and y horizontal (the scenario's ship heading is measured from x). The ship surges steadily along its heading,
which may turn at a constant rate (a circle), and heaves, rolls and pitches
sinusoidally about a point on the waterline below the pad, so rolling also
sways the pad sideways as on a real hull. Motion is a pure
function of time: no state, nothing random, identical on every run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimation.frames import rot_y, rot_z


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll) written out (as ``estimation.frames.body_to_pad``, a few times faster:
    it runs several times per 5 ms physics tick)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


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
        w = self.angular_velocity
        r = np.asarray(point_w, dtype=float) - self.position
        # ω × r written out: np.cross costs ten times more, and this runs several times per physics tick.
        return self.velocity + np.array([w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0]])


@dataclass(frozen=True, slots=True)
class ShipMotionSpec:
    """SI parameters of :class:`ShipMotion` (the scenario's ``[ship]`` converted)."""

    surge_speed: float = 0.0
    heading: float = 0.0  # at t = 0
    turn_rate: float = 0.0  # rad/s, positive turns to port (counter-clockwise seen from above)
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

    def pose(self, t: float) -> DeckPose:
        """The deck pose at time ``t``, with its exact (analytic) linear and angular velocity."""
        s = self.spec
        w_heave, w_roll, w_pitch = (2 * math.pi / s.heave_period_s, 2 * math.pi / s.roll_period_s, 2 * math.pi / s.pitch_period_s)
        a_heave, a_roll, a_pitch = w_heave * t + s.phases[0], w_roll * t + s.phases[1], w_pitch * t + s.phases[2]
        heave, roll, pitch = s.heave_amplitude * math.sin(a_heave), s.roll_amplitude * math.sin(a_roll), s.pitch_amplitude * math.sin(a_pitch)
        heave_rate = s.heave_amplitude * w_heave * math.cos(a_heave)
        roll_rate = s.roll_amplitude * w_roll * math.cos(a_roll)
        pitch_rate = s.pitch_amplitude * w_pitch * math.cos(a_pitch)
        heading = s.heading + s.turn_rate * t
        r_z, r_y = rot_z(heading), rot_y(pitch)
        rotation = rotation_rpy(roll, pitch, heading)
        surge = np.array([math.cos(heading), math.sin(heading), 0.0]) * s.surge_speed
        lever = rotation @ np.array([0.0, 0.0, s.freeboard])  # waterline centre → pad
        position = self._track(heading, t) + np.array([0.0, 0.0, heave]) + lever
        # R = Rz(ψ)·Ry(θ)·Rx(φ): ω = ψ̇·e_z + Rz(ψ)·(θ̇·e_y + Ry(θ)·φ̇·e_x).
        angular_velocity = r_z @ (np.array([0.0, pitch_rate, 0.0]) + r_y @ np.array([roll_rate, 0.0, 0.0]))
        angular_velocity[2] += s.turn_rate
        w = angular_velocity
        swing = np.array([w[1] * lever[2] - w[2] * lever[1], w[2] * lever[0] - w[0] * lever[2], w[0] * lever[1] - w[1] * lever[0]])
        velocity = surge + np.array([0.0, 0.0, heave_rate]) + swing
        return DeckPose(t, rotation, position, velocity, angular_velocity, roll, pitch, heading)

    def _track(self, heading: float, t: float) -> np.ndarray:
        """Where the waterline point has sailed by ``t``: a straight line, or an arc of radius v / turn rate."""
        s = self.spec
        if abs(s.turn_rate) < 1e-9:
            return np.array([math.cos(s.heading), math.sin(s.heading), 0.0]) * (s.surge_speed * t)
        radius = s.surge_speed / s.turn_rate
        return radius * np.array([math.sin(heading) - math.sin(s.heading), math.cos(s.heading) - math.cos(heading), 0.0])
