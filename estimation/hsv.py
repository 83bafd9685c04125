"""HSV colour segmentation of the pad (thesis §4.1.1, Table 4.1).

Thresholds are written in the SPEC's convention (H 0–360°, S and V 0–100 %) so
that a person can read them off a colour picker; :func:`to_opencv_bounds`
converts them to OpenCV's 8-bit HSV (H 0–180, S and V 0–255) at the edge.
A hue interval whose ``low`` exceeds its ``high`` wraps through 0° (red).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from estimation.stats import mean, std


class HsvRange(BaseModel):
    """Inclusive HSV box for one colour: H in degrees (0–360), S and V in percent."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    h: tuple[float, float] = Field(description="hue low, high in degrees; low > high wraps through 0")
    s: tuple[float, float] = Field(description="saturation low, high in percent")
    v: tuple[float, float] = Field(description="value low, high in percent")

    @model_validator(mode="after")
    def _in_range(self) -> "HsvRange":
        for name, (low, high), top in (("h", self.h, 360.0), ("s", self.s, 100.0), ("v", self.v, 100.0)):
            if not (0.0 <= low <= top and 0.0 <= high <= top):
                raise ValueError(f"{name} bounds must lie in 0–{top:g}")
            if name != "h" and low > high:
                raise ValueError(f"{name} low must not exceed high")
        return self


class HsvProfile(BaseModel):
    """The three pad colours' thresholds for one lighting situation (a column pair of Table 4.1)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    green: HsvRange
    orange: HsvRange
    white: HsvRange


def widened(colour: HsvRange, hue_deg: float, saturation_pct: float = 0.0) -> HsvRange:
    """``colour``'s box opened by ``hue_deg`` each side of its hue (through 0° where it reaches it; a box that
    would close the circle spans all of it) and by ``saturation_pct`` each side of its saturation."""
    low, high = colour.h
    width = high - low if low <= high else high + 360.0 - low
    if width + 2.0 * hue_deg >= 360.0:
        hue = (0.0, 360.0)
    else:
        hue = ((low - hue_deg) % 360.0, (high + hue_deg) % 360.0)
        if hue[1] == 0.0 and high + hue_deg > 0.0:
            hue = (hue[0], 360.0)  # up to 360°, not a wrap to 0°
    s_low, s_high = colour.s
    return HsvRange(h=hue, s=(max(0.0, s_low - saturation_pct), min(100.0, s_high + saturation_pct)), v=colour.v)


def to_opencv_bounds(colour: HsvRange) -> list[tuple[np.ndarray, np.ndarray]]:
    """One or two (low, high) uint8 triplets for ``cv2.inRange`` (two when the hue wraps)."""
    s_lo, s_hi = (round(x * 2.55) for x in colour.s)
    v_lo, v_hi = (round(x * 2.55) for x in colour.v)
    h_lo, h_hi = colour.h
    spans = [(h_lo, h_hi)] if h_lo <= h_hi else [(h_lo, 360.0), (0.0, h_hi)]
    bounds = []
    for lo, hi in spans:
        lo8, hi8 = int(np.floor(lo / 2.0)), min(180, int(np.ceil(hi / 2.0)))
        bounds.append((np.array([lo8, s_lo, v_lo], np.uint8), np.array([hi8, s_hi, v_hi], np.uint8)))
    return bounds


def to_hsv(image_bgr: np.ndarray) -> np.ndarray:
    """OpenCV 8-bit HSV (H 0–180) of a BGR frame."""
    return cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)


def segment(hsv: np.ndarray, colour: HsvRange) -> np.ndarray:
    """Binary mask (uint8 0/255) of the pixels of ``hsv`` inside ``colour``'s box."""
    mask: np.ndarray | None = None
    for low, high in to_opencv_bounds(colour):
        part = cv2.inRange(hsv, low, high)
        mask = part if mask is None else cv2.bitwise_or(mask, part)
    assert mask is not None
    return mask


def colour_window(image_bgr: np.ndarray, colour: HsvRange, margin_px: int, step: int = 2) -> tuple[slice, slice] | None:
    """Rows and columns of the frame holding ``colour``, from a look at every ``step``-th pixel; None if none.

    A blob big enough to matter always has sampled pixels, so widening their bounding box by
    ``margin_px`` full-resolution pixels bounds all of it; the full-resolution colour work then
    only runs inside that window (the 3-channel conversion and threshold dominate a frame's cost).
    """
    h, w = image_bgr.shape[:2]
    small = cv2.resize(image_bgr, ((w + step - 1) // step, (h + step - 1) // step), interpolation=cv2.INTER_NEAREST)
    x, y, bw, bh = cv2.boundingRect(segment(to_hsv(small), colour))
    if bw == 0 or bh == 0:
        return None
    x0, y0 = max(0, x * step - margin_px), max(0, y * step - margin_px)
    x1, y1 = min(w, (x + bw) * step + margin_px), min(h, (y + bh) * step + margin_px)
    return slice(y0, y1), slice(x0, x1)


def segment_all(hsv: np.ndarray, profile: HsvProfile) -> dict[str, np.ndarray]:
    """Masks of green, orange and white (thesis Fig. 4.3)."""
    return {name: segment(hsv, getattr(profile, name)) for name in ("green", "orange", "white")}


def learn_range(
    samples_hsv: np.ndarray,
    current: HsvRange,
    rate: float,
    spread: float,
    min_width: tuple[float, float, float],
) -> HsvRange:
    """Move ``current`` towards the colour statistics of confidently labelled pixels.

    ``samples_hsv`` are OpenCV HSV pixels (N×3) known to be this colour (taken
    from a confident detection); the new box is their mean ± ``spread`` standard
    deviations (at least ``min_width`` wide, in H°/S%/V%), blended into the old one
    at ``rate`` so one bad frame cannot throw the thresholds away (thesis §6.1).
    """
    if samples_hsv.shape[0] < 20 or not 0.0 < rate <= 1.0:
        return current
    samples = samples_hsv.reshape(-1, 3).astype(np.float64)
    hue = samples[:, 0] * (np.pi / 90.0)  # OpenCV H 0–180 → radians
    sin_mean, cos_mean = mean(np.sin(hue)), mean(np.cos(hue))
    mean_h = math.degrees(math.atan2(sin_mean, cos_mean)) % 360.0
    resultant = math.hypot(sin_mean, cos_mean)
    std_h = math.degrees(math.sqrt(max(0.0, -2.0 * math.log(max(resultant, 1e-9)))))
    s = samples[:, 1] / 2.55
    v = samples[:, 2] / 2.55

    def blend(old: tuple[float, float], centre: float, half: float, top: float, wrap: bool) -> tuple[float, float]:
        lo, hi = centre - half, centre + half
        if wrap:
            old_lo, old_hi = old
            if old_hi - old_lo >= 360.0:
                return old  # any hue (white): hue carries no information
            old_centre = ((old_lo + ((old_hi - old_lo) % 360.0) / 2.0)) % 360.0
            old_half = ((old_hi - old_lo) % 360.0) / 2.0
            delta = ((centre - old_centre + 180.0) % 360.0) - 180.0
            new_centre = (old_centre + rate * delta) % 360.0
            new_half = min(179.0, old_half + rate * (half - old_half))
            return (round((new_centre - new_half) % 360.0, 3), round((new_centre + new_half) % 360.0, 3))
        lo = old[0] + rate * (max(0.0, lo) - old[0])
        hi = old[1] + rate * (min(top, hi) - old[1])
        return (round(max(0.0, lo), 3), round(min(top, hi), 3))

    half_h = max(min_width[0] / 2.0, spread * std_h)
    half_s = max(min_width[1] / 2.0, spread * std(s))
    half_v = max(min_width[2] / 2.0, spread * std(v))
    return HsvRange(
        h=blend(current.h, mean_h, half_h, 360.0, True),
        s=blend(current.s, mean(s), half_s, 100.0, False),
        v=blend(current.v, mean(v), half_v, 100.0, False),
    )
