"""Dead reckoning of thesis §4.3: integrate navdata velocity from the last fix.

The thesis' three corrections are kept: a calibration phase that learns the
sensors' standstill bias (subtracted afterwards), a dead-band that zeroes
readings smaller than the standstill fluctuation (so a hovering drone does not
drift on paper), and the yaw bookkeeping — heading changes are taken from the
IMU's own yaw with the ±180° wrap corrected (Algorithm 2), and body-frame
displacement is rotated into the pad frame by the current pad-frame yaw
(eq. 4.18, written here as ``R_z(ψ)`` because our ψ is the body's yaw in L).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from estimation.frames import rot_z, wrap_angle
from estimation.fused import InertialSample


class DeadReckoningSettings(BaseModel):
    """``[filter.dead_reckoning]``: thesis §4.3 corrections."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    calibration_s: float = Field(ge=0, description="standstill time averaged into the bias (thesis: 10 s)")
    velocity_deadband: float = Field(ge=0, description="m/s; body-velocity components below this count as zero")
    max_step_s: float = Field(gt=0, description="a navdata gap longer than this is not integrated across")


@dataclass(frozen=True, slots=True)
class DeadReckoningState:
    t: float
    position: np.ndarray  # (3,) pad frame, m
    yaw: float  # pad frame, rad
    since_fix_s: float  # time integrated since the last fix


class DeadReckoning:
    """Position/yaw in the pad frame from a fix plus integrated navdata."""

    def __init__(self, settings: DeadReckoningSettings) -> None:
        self._settings = settings
        self._bias = np.zeros(3)
        self._calibration: list[np.ndarray] = []
        self._calibration_start: float | None = None
        self._calibrated = settings.calibration_s == 0.0
        self._position: np.ndarray | None = None
        self._yaw = 0.0
        self._imu_yaw: float | None = None
        self._t: float | None = None
        self._fix_t = 0.0

    @property
    def calibrated(self) -> bool:
        return self._calibrated

    @property
    def bias(self) -> np.ndarray:
        return self._bias.copy()

    @property
    def initialised(self) -> bool:
        return self._position is not None

    def add_calibration_sample(self, sample: InertialSample) -> bool:
        """Feed a standstill sample; returns True once the calibration period is complete."""
        if self._calibrated:
            return True
        if self._calibration_start is None:
            self._calibration_start = sample.t
        self._calibration.append(np.asarray(sample.velocity, dtype=float))
        if sample.t - self._calibration_start >= self._settings.calibration_s:
            self._bias = np.mean(np.stack(self._calibration), axis=0)
            self._calibrated = True
            self._calibration.clear()
        return self._calibrated

    def corrected_velocity(self, velocity_body: np.ndarray) -> np.ndarray:
        """Bias removed, dead-band applied (thesis §4.3 corrections one and two)."""
        v = np.asarray(velocity_body, dtype=float) - self._bias
        v[np.abs(v) < self._settings.velocity_deadband] = 0.0
        return v

    def fix(self, t: float, position: np.ndarray, yaw: float) -> None:
        """Restart from a known pose (a vision estimate): 'the last known position'."""
        self._position = np.asarray(position, dtype=float).reshape(3).copy()
        self._yaw = wrap_angle(yaw)
        self._fix_t = t
        self._t = t

    def update(self, sample: InertialSample) -> DeadReckoningState | None:
        """Integrate one navdata sample; None until a first fix exists."""
        delta_yaw = 0.0 if self._imu_yaw is None else wrap_angle(sample.yaw - self._imu_yaw)
        self._imu_yaw = sample.yaw
        if self._position is None or self._t is None:
            return None
        dt = sample.t - self._t
        self._t = max(self._t, sample.t)
        if dt <= 0.0:
            return self.state()
        self._yaw = wrap_angle(self._yaw + delta_yaw)
        if dt <= self._settings.max_step_s:
            v_body = self.corrected_velocity(sample.velocity)
            step = v_body * dt
            if sample.acceleration is not None:
                step = step + 0.5 * dt * dt * np.asarray(sample.acceleration, dtype=float)
            self._position = self._position + rot_z(self._yaw) @ step
        return self.state()

    def state(self) -> DeadReckoningState | None:
        if self._position is None or self._t is None:
            return None
        return DeadReckoningState(self._t, self._position.copy(), self._yaw, self._t - self._fix_t)
