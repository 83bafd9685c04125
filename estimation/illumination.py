"""Brightness normalisation of a dim frame before colour segmentation (dusk).

At dusk the whole frame is dark: the pad's green sits at a few percent of full scale, below any
fixed V threshold, while its hue and saturation (ratios of the channels) are still those of the
pad. Scaling the frame so that its bright end (the deck's markings, the ring, the H) lands where
it would in daylight brings the green back inside the colour boxes without widening them, so the
sea, the bare deck and its markings stay outside. A light box filter first takes the edge off the
sensor noise the gain amplifies (a dark pixel's hue is mostly noise otherwise).

Frames that are bright enough are returned unchanged (gain 1): daylight segmentation stays exactly as it
was tuned, and costs one percentile on a subsampled frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

_SAMPLE_STEP_PX = 4  # the brightness statistic is read off every 4th pixel: a percentile needs no more


@dataclass(frozen=True, slots=True)
class Normalised:
    """A frame scaled (and when noisy smoothed) for the whole pipeline, and the gain used (1.0: untouched)."""

    image_bgr: np.ndarray
    gain: float
    noisy: bool  # the gain amplified the sensor noise enough to smooth it first


def bright_level(image_bgr: np.ndarray, percentile: float) -> float:
    """The ``percentile`` of the per-pixel brightest channel (8-bit DN) over a subsampled frame.

    Read off a 256-bin histogram (a tenth of the cost of sorting the samples; it runs on every frame).
    """
    h, w = image_bgr.shape[:2]
    step = _SAMPLE_STEP_PX
    small = cv2.resize(image_bgr, ((w + step - 1) // step, (h + step - 1) // step), interpolation=cv2.INTER_NEAREST)
    blue, green, red = cv2.split(small)
    brightest = cv2.max(cv2.max(blue, green), red)
    cumulative = np.cumsum(cv2.calcHist([brightest], [0], None, [256], [0, 256]).ravel())
    return float(np.searchsorted(cumulative, percentile / 100.0 * cumulative[-1]))


def normalise_brightness(
    image_bgr: np.ndarray, percentile: float, below_dn: float, target_dn: float, max_gain: float, noisy_gain: float, fade: float = 0.0, strong_gain: float = math.inf
) -> Normalised:
    """Scale a frame whose ``percentile`` brightness is under ``below_dn`` so that it reaches ``target_dn`` (gain at most ``max_gain``).

    The gain fades in over the band ``fade × below_dn`` under the threshold (log-linear, from 1 at
    ``below_dn`` to the full gain at its bottom), so a frame's gain is a continuous function of its
    brightness: with a step, the same dusk scene jumped between gain 1 and 2.3 as the H grew in the view,
    and colours learnt on one side of the step missed the pad on the other.

    Above ``noisy_gain`` the frame is box-filtered (3×3, 5×5 above ``strong_gain``) before the gain:
    amplified sensor noise would otherwise scatter a dark pixel's hue, and (tried) locating edges on the
    unfiltered frame instead loses more to noise than the filter costs in sharpness. A bright frame comes
    back as it is.
    """
    level = bright_level(image_bgr, percentile)
    gain = min(max_gain, target_dn / max(level, 1.0))
    if level >= below_dn or gain <= 1.0:
        return Normalised(image_bgr, 1.0, False)
    if fade > 0.0:
        weight = min(1.0, (below_dn - level) / (fade * below_dn))
        gain = gain**weight
    noisy = gain > noisy_gain
    size = 5 if gain > strong_gain else 3
    source = cv2.blur(image_bgr, (size, size)) if noisy else image_bgr
    return Normalised(cv2.convertScaleAbs(source, alpha=gain), gain, noisy)
