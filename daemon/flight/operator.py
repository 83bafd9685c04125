"""The operator-flown modes: MANUAL sticks, SETPOINT (the sticks move the set-point), and an EXTERNAL
controller's pad-frame velocities.

Each input is checked when it arrives (a bad one is refused naming what was
wrong, never flown) and expires on its own: sticks after
``manual_stick_timeout_s``, an external command after its ``hold_s``. An
expired input, a pad out of sight in MANUAL or a missing estimate is a hover.
"""

from __future__ import annotations

import math

import numpy as np

from daemon.control.pid import Move, PositionController, Setpoint, clamp_setpoint
from daemon.control.settings import ControlSettings, SafetySettings
from daemon.interface import CommandRejected, SetPointOutOfRange
from estimation.frames import wrap_angle
from estimation.fused import FusedEstimate

Sticks = tuple[float, float, float, float]


class OperatorModes:
    """The latest stick and external-controller inputs and what MANUAL, SETPOINT and EXTERNAL make of them."""

    def __init__(self, control: ControlSettings, safety: SafetySettings) -> None:
        self.control = control
        self.safety = safety
        self._sticks: Sticks = (0.0, 0.0, 0.0, 0.0)
        self._sticks_t: float | None = None
        self._external: Sticks | None = None
        self._external_until = -math.inf

    def set_sticks(self, x: float, y: float, z: float, yaw: float, t: float) -> None:
        """Stick positions in [-1, 1]: x forward, y left, z up, yaw counter-clockwise."""
        values = (x, y, z, yaw)
        for name, value in zip(("x", "y", "z", "yaw"), values):
            if not (math.isfinite(value) and -1.0 <= value <= 1.0):
                raise CommandRejected(f"stick {name}={value!r} outside [-1, 1]")
        self._sticks = values
        self._sticks_t = t

    def set_external(self, vx: float, vy: float, vz: float, yaw_rate: float, hold_s: float, t: float) -> None:
        """An external controller's pad-frame velocity wish (m/s, rad/s), valid for ``hold_s``."""
        c = self.control
        for name, value, limit in (("vx", vx, c.max_external_velocity), ("vy", vy, c.max_external_velocity), ("vz", vz, c.max_external_velocity), ("yaw_rate", yaw_rate, c.max_external_yaw_rate)):
            if not math.isfinite(value):
                raise CommandRejected(f"{name} is not a finite number")
            if abs(value) > limit:
                raise SetPointOutOfRange(name, value, -limit, limit)
        if not (math.isfinite(hold_s) and 0.0 < hold_s <= 2.0):
            raise CommandRejected(f"hold_s={hold_s!r} outside (0, 2] s")
        self._external = (vx, vy, vz, yaw_rate)
        self._external_until = t + min(hold_s, self.safety.external_timeout_s)

    def _sticks_live(self, t: float) -> bool:
        return self._sticks_t is not None and t - self._sticks_t <= self.safety.manual_stick_timeout_s

    def manual(self, t: float, vision_age: float | None, warnings: list[str]) -> tuple[Move | None, str]:
        """MANUAL: the sticks as tilt, climb and yaw rate — while the pad is in sight (dead-man), else a hover."""
        if not self._sticks_live(t):
            return None, "manual: no stick input"
        if vision_age is None or vision_age > self.safety.manual_vision_timeout_s:
            warnings.append("dead-man: pad out of sight in MANUAL → hover")
            return None, "manual: pad lost, hovering"
        x, y, z, yaw = self._sticks
        c = self.control
        return Move(roll=-y * c.max_horizontal, pitch=x * c.max_horizontal, gaz=z * c.max_vertical, yaw=yaw * c.max_yaw_rate), ""

    def steered(self, t: float, setpoint: Setpoint, last_tick: float | None) -> Setpoint:
        """SETPOINT: live sticks move the set-point at ``stick_speed`` (within the set-point box) since the last tick."""
        if not self._sticks_live(t) or last_tick is None:
            return setpoint
        c = self.control
        dt = min(max(t - last_tick, 0.0), 0.2)
        x, y, z, yaw = self._sticks
        moved = np.array(setpoint.position) + np.array([x, y, z]) * c.stick_speed * dt
        return Setpoint(clamp_setpoint(moved, c), wrap_angle(setpoint.yaw + yaw * c.stick_yaw_rate * dt))

    def fly_setpoint(self, t: float, estimate: FusedEstimate | None, setpoint: Setpoint | None, controller: PositionController) -> tuple[Move | None, str]:
        """SETPOINT: ``controller`` (the thesis') flies to the set-point on the estimate."""
        if estimate is None or setpoint is None:
            return None, "set-point: no estimate, hovering"
        return controller.update(t, setpoint, estimate.position, estimate.velocity, estimate.yaw), ""

    def external(self, t: float, estimate: FusedEstimate | None, warnings: list[str]) -> tuple[Move | None, str]:
        """EXTERNAL: track the wished velocity on the estimate, never pushing further out of the set-point box."""
        if self._external is None or t > self._external_until:
            warnings.append("external controller silent → hover")
            return None, "external: command expired"
        if estimate is None:
            return None, "external: no estimate, hovering"
        s, c = self.safety, self.control
        wish = np.array(self._external[:3], dtype=float)
        # The set-point box is a geofence: no velocity component may push further out of it.
        lo, hi = np.array(c.setpoint_min), np.array(c.setpoint_max)
        wish[(estimate.position <= lo) & (wish < 0)] = 0.0
        wish[(estimate.position >= hi) & (wish > 0)] = 0.0
        error = wish - np.asarray(estimate.velocity, dtype=float)
        ux, uy = error[0] * s.external_gain, error[1] * s.external_gain
        c_yaw, s_yaw = math.cos(estimate.yaw), math.sin(estimate.yaw)
        forward, left = c_yaw * ux + s_yaw * uy, -s_yaw * ux + c_yaw * uy
        lim = c.max_horizontal
        scale = max(1.0, abs(forward) / lim, abs(left) / lim)
        gaz = max(-c.max_vertical, min(c.max_vertical, float(error[2]) * s.external_gain))
        yaw = max(-c.max_yaw_rate, min(c.max_yaw_rate, self._external[3] / max(c.stick_yaw_rate, 1e-6) * c.max_yaw_rate))
        return Move(roll=-left / scale, pitch=forward / scale, gaz=gaz, yaw=yaw), ""
