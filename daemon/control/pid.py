"""Per-axis PID to a pad-frame set-point, output as a normalised PCMD (thesis §4.5).

Each axis (x, y, z, yaw) has its own PID as in the thesis. The horizontal
output is computed in the pad frame and rotated into the body frame by the
estimated yaw before it becomes roll/pitch, so the drone flies toward the
set-point whatever its heading. Saturation clamps each output to its
configured limit; anti-windup clamps the integral term and stops integrating
while the output is saturated in the error's direction.

Command convention (FLU-normalised, fractions of the drone's maxima):
positive roll moves right (−y), positive pitch moves forward (+x), positive
gaz climbs, positive yaw turns counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from daemon.control.settings import ControlSettings, GainSet, PidGains
from daemon.interface import CommandRejected, SetPointOutOfRange
from estimation.frames import wrap_angle


@dataclass(frozen=True, slots=True)
class Setpoint:
    """Desired body pose in the pad frame, and the set-point's own velocity (for the D term)."""

    position: tuple[float, float, float]
    yaw: float = 0.0
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Move:
    """One PCMD in the project's FLU-normalised convention, each in [-1, 1]."""

    roll: float
    pitch: float
    gaz: float
    yaw: float

    def __post_init__(self) -> None:
        for name in ("roll", "pitch", "gaz", "yaw"):
            value = getattr(self, name)
            if not (math.isfinite(value) and -1.0 <= value <= 1.0):
                raise ValueError(f"move {name} must be a finite number in [-1, 1], got {value!r}")


def validate_setpoint(setpoint: Setpoint, settings: ControlSettings) -> Setpoint:
    """Raise :class:`SetPointOutOfRange` naming the axis when a set-point is out of bounds."""
    for axis, value, lo, hi in zip("xyz", setpoint.position, settings.setpoint_min, settings.setpoint_max):
        if not math.isfinite(value):
            raise CommandRejected(f"set-point {axis} is not a finite number")
        if not lo <= value <= hi:
            raise SetPointOutOfRange(axis, value, lo, hi)
    if not math.isfinite(setpoint.yaw):
        raise CommandRejected("set-point yaw is not a finite number")
    return Setpoint(setpoint.position, wrap_angle(setpoint.yaw), setpoint.velocity)


def clamp_setpoint(position: np.ndarray, settings: ControlSettings, lowest: float | None = None) -> tuple[float, float, float]:
    """Planner-generated set-points are clamped (a planner must never command past the limits); ``lowest``
    replaces the lowest height for a landing's committed descent, which flies down onto the deck."""
    lo, hi = np.array(settings.setpoint_min), np.array(settings.setpoint_max)
    if lowest is not None:
        lo[2] = lowest
    x, y, z = np.clip(np.asarray(position, dtype=float), lo, hi)
    return float(x), float(y), float(z)


class AxisPid:
    """One PID with output saturation and clamped, conditional integration."""

    def __init__(self, gains: PidGains, output_limit: float, integral_limit: float) -> None:
        self.gains = gains
        self.output_limit = output_limit
        self.integral_limit = integral_limit
        self.integral = 0.0  # ∫e dt

    def reset(self) -> None:
        self.integral = 0.0

    def update(self, error: float, error_rate: float, dt: float) -> float:
        g = self.gains
        unsaturated = g.kp * error + g.ki * self.integral + g.kd * error_rate
        saturated_same_way = abs(unsaturated) >= self.output_limit and math.copysign(1.0, unsaturated) == math.copysign(1.0, error)
        if dt > 0.0 and g.ki > 0.0 and not saturated_same_way:
            self.integral += error * dt
            bound = self.integral_limit / g.ki
            self.integral = max(-bound, min(bound, self.integral))
        output = g.kp * error + g.ki * self.integral + g.kd * error_rate
        return max(-self.output_limit, min(self.output_limit, output))


class PositionController:
    """The four axis PIDs (Table 4.2 by default) and the pad → body rotation of their output."""

    def __init__(self, settings: GainSet) -> None:
        self.settings = settings
        s = settings
        self.x = AxisPid(s.x, s.max_horizontal, s.integral_limit)
        self.y = AxisPid(s.y, s.max_horizontal, s.integral_limit)
        self.z = AxisPid(s.z, s.max_vertical, s.integral_limit)
        self.yaw = AxisPid(s.yaw, s.max_yaw_rate, s.integral_limit)
        self._last_t: float | None = None

    def reset(self) -> None:
        for pid in (self.x, self.y, self.z, self.yaw):
            pid.reset()
        self._last_t = None

    def turn_frame(self, angle: float) -> None:
        """The pad frame the errors are measured in turned by ``angle`` (an estimator's restart): the x and y
        integrals — the steady push against the wind — are the same vector in the new frame."""
        c, s = math.cos(angle), math.sin(angle)
        ix, iy = self.x.integral, self.y.integral
        self.x.integral, self.y.integral = c * ix - s * iy, s * ix + c * iy

    def update(self, t: float, setpoint: Setpoint, position: np.ndarray, velocity: np.ndarray, yaw: float) -> Move:
        """PCMD toward ``setpoint`` from the estimated pad-frame position/velocity/yaw."""
        dt = 0.0 if self._last_t is None else max(t - self._last_t, 0.0)
        self._last_t = t
        error = np.asarray(setpoint.position, dtype=float) - np.asarray(position, dtype=float)
        error_rate = np.asarray(setpoint.velocity, dtype=float) - np.asarray(velocity, dtype=float)
        ux = self.x.update(float(error[0]), float(error_rate[0]), dt)
        uy = self.y.update(float(error[1]), float(error_rate[1]), dt)
        uz = self.z.update(float(error[2]), float(error_rate[2]), dt)
        uyaw = self.yaw.update(wrap_angle(setpoint.yaw - yaw), 0.0, dt)
        forward, left = body_from_pad_xy(ux, uy, yaw)
        limit = self.settings.max_horizontal
        # Rotation can push a component past the limit; scale both to keep the direction.
        scale = max(1.0, abs(forward) / limit, abs(left) / limit)
        forward, left = forward / scale, left / scale
        return Move(roll=-left, pitch=forward, gaz=uz, yaw=uyaw)


def body_from_pad_xy(x: float, y: float, yaw: float) -> tuple[float, float]:
    """A horizontal pad-frame vector expressed in the body frame (R_z(yaw)^T)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * x + s * y, -s * x + c * y
