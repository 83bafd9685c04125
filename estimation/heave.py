"""Prediction of the deck's heave a second or two ahead: where will it be, and will it be calm?

The EKF tracks the heave ``h``, its rate and its period as a lightly damped
oscillator (the damping is the model's way of forgetting, not the sea's).
Over the second or two a touchdown takes the swell keeps its energy, so the
prediction here is the undamped oscillator through the current (h, ḣ) at the
learnt period: h(t) = h₀ cos ωt + (ḣ₀/ω) sin ωt.
"""

from __future__ import annotations

import math

_STEP_S = 0.02  # time step of the contact search: 1 cm of descent at 0.5 m/s


def heave_in(heave: float, rate: float, period_s: float, dt: float) -> tuple[float, float]:
    """(heave, heave rate) ``dt`` seconds from now; an infinite period means no swell (the rate holds)."""
    if not math.isfinite(period_s):
        return heave + rate * dt, rate
    w = 2.0 * math.pi / period_s
    c, s = math.cos(w * dt), math.sin(w * dt)
    return heave * c + rate / w * s, -heave * w * s + rate * c


def amplitude(heave: float, rate: float, period_s: float) -> float:
    """The swell's amplitude (m) through the current heave and rate."""
    if not math.isfinite(period_s):
        return abs(heave)
    w = 2.0 * math.pi / period_s
    return math.hypot(heave, rate / w)


def contact_in(height: float, descent_speed: float, heave: float, rate: float, period_s: float, contact_height: float, horizon_s: float) -> float | None:
    """When a drone ``height`` m above the deck's mean level, sinking at ``descent_speed`` (m/s, in the world),
    first comes within ``contact_height`` of the heaving deck; None if not within ``horizon_s``."""
    t = 0.0
    while t <= horizon_s:
        deck, _ = heave_in(heave, rate, period_s, t)
        if height - descent_speed * t - deck <= contact_height:
            return t
        t += _STEP_S
    return None
