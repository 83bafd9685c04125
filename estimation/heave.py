"""Prediction of the deck's heave a second or two ahead: when will it be calm?

The EKF tracks the heave ``h`` and its rate as a lightly damped oscillator
(its damping is the model's way of forgetting, not the sea's). Over the
second or two a touchdown takes, the swell keeps its energy, so the
prediction here is the undamped oscillator through the current (h, ḣ) at
the model's period: h(t) = h₀ cos ωt + (ḣ₀/ω) sin ωt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class HeavePredictor:
    """The deck's heave ahead of now, from its current heave and rate."""

    period_s: float

    @property
    def omega(self) -> float:
        return 2.0 * math.pi / self.period_s

    def rate_in(self, heave: float, rate: float, dt: float) -> float:
        """The heave rate (m/s) ``dt`` seconds from now."""
        w = self.omega
        return -heave * w * math.sin(w * dt) + rate * math.cos(w * dt)
