"""HORIZONTAL_APPROACH and DESCEND: over the pad at the current height, then down while centred.

The approach ramps the set-point over the pad (never below the approach
height) and hands over to the descent once centred within the acceptance
radius for ``centred_time_s``. The descent lowers the set-point only while
within ``hold_radius_factor`` acceptance radii (beyond, it holds its height),
never more than 0.5 m ahead of the drone, and hands over to FINAL at the
final-approach height. Either goes around when the estimate is unsafe.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from daemon.control.guidance import Guidance
from daemon.control.landing_geometry import height_over_mean
from daemon.control.landing_types import LandingInputs, Phase
from daemon.control.settings import LandingSettings
from estimation.fused import FusedEstimate

if TYPE_CHECKING:
    from daemon.control.landing import AutonomousLanding


class Approach:
    """The approach's and the descent's heights and the centring timer."""

    def __init__(self, landing: AutonomousLanding, settings: LandingSettings) -> None:
        self._landing = landing
        self.settings = settings
        self._z = settings.approach_height  # the approach's height over the deck's mean level
        self._descent_z: float | None = None
        self._centred_since: float | None = None

    def on_enter(self) -> None:
        """Any change of phase restarts the centring timer."""
        self._centred_since = None

    def begin(self, t: float, estimate: FusedEstimate, reason: str) -> None:
        """Enter HORIZONTAL_APPROACH at the current height, never below ``approach_height``."""
        self._z = max(height_over_mean(estimate), self.settings.approach_height)
        self._landing.enter(t, Phase.HORIZONTAL_APPROACH, reason)

    def approach(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s, landing = self.settings, self._landing
        reason = landing.geometry.unsafe_reason(estimate, approach=True)
        if reason is not None:
            return landing.recovery.begin_go_around(t, estimate, reason)
        assert estimate is not None
        z = self._z
        start = np.array([float(estimate.position[0]), float(estimate.position[1]), z])
        # The view's footprint grows with height, and so may the speed: a pad out of view must be reached
        # before its estimate's σ outgrows that footprint (at 10 m the ship outran a 0.6 m/s approach).
        speed = s.approach_speed * max(1.0, z / s.approach_speed_height)
        target = landing.ramp.toward(t, start, np.array([0.0, 0.0, z]), speed)
        offset = math.hypot(float(estimate.position[0]), float(estimate.position[1]))
        radius = landing.geometry.acceptance_radius(float(estimate.position[2]))
        if offset <= radius:
            if self._centred_since is None:
                self._centred_since = t
            elif t - self._centred_since >= s.centred_time_s:
                self._descent_z = z
                return landing.switch(t, Phase.DESCEND, f"centred within {radius:.2f} m for {s.centred_time_s:.1f} s", estimate, inputs)
        else:
            self._centred_since = None
        return landing.setpoints.to(tuple(float(v) for v in target), tuple(float(v) for v in landing.ramp.velocity))

    def descend(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s, landing = self.settings, self._landing
        reason = landing.geometry.unsafe_reason(estimate)
        if reason is not None:
            return landing.recovery.begin_go_around(t, estimate, reason)
        assert estimate is not None and self._descent_z is not None
        height = height_over_mean(estimate)
        final_z = landing.geometry.final_z(estimate)
        offset = math.hypot(float(estimate.position[0]), float(estimate.position[1]))
        radius = landing.geometry.acceptance_radius(float(estimate.position[2]))
        dt = 0.0 if landing.last_tick is None else max(0.0, min(t - landing.last_tick, 0.2))
        velocity = (0.0, 0.0, 0.0)
        if offset <= s.hold_radius_factor * radius:
            # Descend the set-point, but never run more than 0.5 m ahead of the drone.
            self._descent_z = max(min(self._descent_z - s.descent_speed * dt, self._descent_z), height - 0.5, final_z - 0.05)
            velocity = (0.0, 0.0, -s.descent_speed)
        if height <= final_z:
            reason = f"down to the final-approach height, {s.final_height} m over the deck's crest ({final_z:.2f} m over its mean)"
            return landing.switch(t, Phase.FINAL, reason, estimate, inputs)
        return landing.setpoints.to((0.0, 0.0, self._descent_z), velocity)
