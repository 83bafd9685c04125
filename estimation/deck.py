"""The ship's landing deck around the pad: what the drone's own sensors see below it.

The AR.Drone's optical flow measures velocity relative to whatever surface is
below — the deck, which sails with the ship, or the water, which does not —
and its ultrasound ranges to the deck only over the deck. So the estimator
must know where the deck ends. ``[deck]`` gives the deck as a rectangle in the
pad frame (x along the arrow); ``over_probability`` says how likely a drone
whose position estimate is Gaussian is to be over it.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class DeckGeometry(BaseModel):
    """``[deck]``: the deck rectangle around the pad, axes along the pad frame's."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    length: float = Field(gt=0, description="m, the deck's extent along the pad's x (the arrow)")
    width: float = Field(gt=0, description="m, the deck's extent along the pad's y")
    pad_offset: tuple[float, float] = Field(description="m, the pad centre relative to the deck centre (x, y)")

    @property
    def centre(self) -> tuple[float, float]:
        """The deck centre in the pad frame."""
        return -self.pad_offset[0], -self.pad_offset[1]

    def margin(self, x: float, y: float) -> float:
        """Distance (m) from (x, y) to the nearest deck edge: positive inside, negative over the water."""
        cx, cy = self.centre
        return min(self.length / 2 - abs(x - cx), self.width / 2 - abs(y - cy))

    def over_probability(self, x: float, y: float, covariance: np.ndarray) -> float:
        """P(over the deck) for a position N((x, y), covariance): the product of the two axes' interval
        probabilities (their correlation is ignored; it matters only near a corner)."""
        cov = np.asarray(covariance, dtype=float)
        cx, cy = self.centre
        p = 1.0
        for value, centre, half, var in ((x, cx, self.length / 2, cov[0, 0]), (y, cy, self.width / 2, cov[1, 1])):
            sigma = math.sqrt(max(float(var), 1e-12))
            p *= _normal_cdf((centre + half - value) / sigma) - _normal_cdf((centre - half - value) / sigma)
        return min(1.0, max(0.0, p))


def _normal_cdf(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))
