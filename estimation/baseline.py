"""The thesis' estimator chain as one object: median+mean filter, then dead reckoning.

Vision fixes go through :class:`MedianMeanFilter` (§4.2); the filtered pose
re-anchors :class:`DeadReckoning` (§4.3), which integrates navdata in between
and carries on alone when vision drops out. The thesis published no
uncertainty; we attach an honest one: the fixes' own covariance reduced by
the averaging, plus a dead-reckoning term growing with the time since the
last fix, so the baseline can be compared with the EKF on equal terms.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from estimation.dead_reckoning import DeadReckoning, DeadReckoningSettings
from estimation.filters import FilterSettings, MedianMeanFilter
from estimation.frames import rot_z
from estimation.fused import EstimateSource, FusedEstimate, InertialSample, VisionFix


class BaselineSettings(BaseModel):
    """``[filter]``: the thesis chain (filter windows, dead reckoning, stated uncertainty)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    median_window: int = Field(ge=1, le=50, description="M of eq. 4.15")
    mean_window: int = Field(ge=1, le=50, description="N of eq. 4.15")
    vision_timeout_s: float = Field(gt=0, description="after this without a fix the source reads dead reckoning")
    reset_after_gap_s: float = Field(gt=0, description="a vision gap this long empties the filter windows")
    drift_std_per_s: float = Field(ge=0, description="m/s; dead-reckoning position std growth per second since the fix")
    yaw_drift_std_per_s: float = Field(ge=0, description="rad/s; dead-reckoning yaw std growth")
    dead_reckoning: DeadReckoningSettings

    @property
    def filter(self) -> FilterSettings:
        return FilterSettings(median_window=self.median_window, mean_window=self.mean_window)


class BaselineEstimator:
    """Thesis §4.2 + §4.3 as a stream estimator with the same output type as the EKF."""

    def __init__(self, settings: BaselineSettings) -> None:
        self._s = settings
        self._filter = MedianMeanFilter.from_settings(settings.filter)
        self.dead_reckoning = DeadReckoning(settings.dead_reckoning)
        self._last_fix: VisionFix | None = None
        self._last_velocity = np.zeros(3)
        self._fix_cov = np.eye(4) * 0.01
        self._fix_interval = 0.1  # s between fixes, smoothed: sets the filter's lag

    def on_navdata(self, sample: InertialSample, standstill: bool = False) -> None:
        if standstill and not self.dead_reckoning.calibrated:
            self.dead_reckoning.add_calibration_sample(sample)
        state = self.dead_reckoning.update(sample)
        if state is not None:
            self._last_velocity = rot_z(state.yaw) @ self.dead_reckoning.corrected_velocity(sample.velocity)

    def on_vision(self, fix: VisionFix) -> None:
        if self._last_fix is not None and fix.t - self._last_fix.t > self._s.reset_after_gap_s:
            self._filter.reset()
        yaw = fix.yaw
        if yaw is None and self.dead_reckoning.initialised:
            yaw = self.dead_reckoning.state().yaw  # keep heading from integration when vision has none
        filtered = self._filter.update(fix.t, fix.position, yaw)
        self.dead_reckoning.fix(fix.t, filtered.position, filtered.yaw if filtered.yaw is not None else 0.0)
        averaged = max(1, min(filtered.samples, self._s.median_window)) * self._s.mean_window
        if self._last_fix is not None:
            gap = fix.t - self._last_fix.t
            if 0.0 < gap < self._s.reset_after_gap_s:
                self._fix_interval = 0.8 * self._fix_interval + 0.2 * gap
        self._fix_cov = np.asarray(fix.covariance, dtype=float) / averaged
        if fix.yaw is None:
            self._fix_cov[3, 3] = max(self._fix_cov[3, 3], (math.pi / 2) ** 2)
        self._last_fix = fix

    def estimate(self, t: float) -> FusedEstimate | None:
        state = self.dead_reckoning.state()
        if state is None or self._last_fix is None:
            return None
        age = max(t - self._last_fix.t, 0.0)
        # Extrapolate from the last integrated sample to t with the last velocity.
        position = state.position + self._last_velocity * max(t - state.t, 0.0)
        cov = np.zeros((7, 7))
        drift = (self._s.drift_std_per_s * age) ** 2
        # The windows delay the output by about (M-1)/2 + (N-1)/2 fix intervals: at speed that is error too.
        lag = ((self._s.median_window - 1) / 2 + (self._s.mean_window - 1) / 2) * self._fix_interval
        for i in range(3):
            cov[i, i] = self._fix_cov[i, i] + drift + (lag * float(self._last_velocity[i])) ** 2
            cov[3 + i, 3 + i] = 0.1**2
        cov[6, 6] = self._fix_cov[3, 3] + (self._s.yaw_drift_std_per_s * age) ** 2
        source = EstimateSource.VISION if age <= self._s.vision_timeout_s else EstimateSource.DEAD_RECKONING
        return FusedEstimate(t=t, position=position, velocity=self._last_velocity.copy(), yaw=state.yaw, covariance=cov, source=source, vision_age_s=age)
