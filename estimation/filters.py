"""The thesis' median + mean filter (§4.2, eq. 4.15) over a pose stream.

A moving median (window M) suppresses impulse noise from false detections;
a moving mean (window N) over the median outputs low-passes the remaining
jitter. The thesis uses M = N = 3. Yaw is filtered on the circle (unwrapped
relative to the newest sample) so a ±180° crossing does not average to 0.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from estimation.frames import wrap_angle


class FilterSettings(BaseModel):
    """``[filter]``: window sizes of the baseline filter (thesis §4.2)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    median_window: int = Field(3, ge=1, le=50, description="M, samples in the moving median")
    mean_window: int = Field(3, ge=1, le=50, description="N, median outputs in the moving mean")


@dataclass(frozen=True, slots=True)
class FilteredPose:
    """One filter output: body pose in the pad frame at the newest input's time."""

    t: float
    position: np.ndarray  # (3,) m
    yaw: float | None  # rad; None while no input carried a yaw
    samples: int  # how many raw inputs are in the median window (warm-up < M)


class MedianMeanFilter:
    """Eq. 4.15: ``m_i = median(x_i..x_{i-M+1})``, ``y_i = mean(m_i..m_{i-N+1})``."""

    def __init__(self, median_window: int = 3, mean_window: int = 3) -> None:
        if median_window < 1 or mean_window < 1:
            raise ValueError("filter windows must be at least 1")
        self._raw: deque[np.ndarray] = deque(maxlen=median_window)
        self._raw_yaw: deque[float] = deque(maxlen=median_window)
        self._medians: deque[np.ndarray] = deque(maxlen=mean_window)
        self._median_yaws: deque[float] = deque(maxlen=mean_window)

    @classmethod
    def from_settings(cls, settings: FilterSettings) -> "MedianMeanFilter":
        return cls(settings.median_window, settings.mean_window)

    def reset(self) -> None:
        """Forget history, e.g. after a long vision gap (old samples are stale, not noise)."""
        self._raw.clear()
        self._raw_yaw.clear()
        self._medians.clear()
        self._median_yaws.clear()

    def update(self, t: float, position: np.ndarray, yaw: float | None) -> FilteredPose:
        position = np.asarray(position, dtype=float).reshape(3)
        if not np.all(np.isfinite(position)):
            raise ValueError("filter input position must be finite")
        self._raw.append(position)
        median = np.median(np.stack(self._raw), axis=0)
        self._medians.append(median)
        mean = np.mean(np.stack(self._medians), axis=0)
        yaw_out = None
        if yaw is not None and math.isfinite(yaw):
            self._raw_yaw.append(float(yaw))
        if self._raw_yaw:
            yaw_median = _circular_median(self._raw_yaw)
            self._median_yaws.append(yaw_median)
            yaw_out = _circular_mean(self._median_yaws)
        return FilteredPose(t=t, position=mean, yaw=yaw_out, samples=len(self._raw))


def _unwrapped_about(values: deque[float], reference: float) -> np.ndarray:
    return np.array([reference + wrap_angle(v - reference) for v in values])


def _circular_median(values: deque[float]) -> float:
    return wrap_angle(float(np.median(_unwrapped_about(values, values[-1]))))


def _circular_mean(values: deque[float]) -> float:
    return wrap_angle(float(np.mean(_unwrapped_about(values, values[-1]))))
