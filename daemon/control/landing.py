"""Autonomous landing: a PX4 precision-landing style state machine.

Unlike the thesis' planner it decides, every tick, whether it is still safe
to continue, and says why whenever it changes its mind:

- SEARCH: climb to the search height and fly a widening spiral (about the
  pad's last estimated position, or open-loop when there is none) until the
  pad has been seen in several consecutive fresh fixes.
- HORIZONTAL_APPROACH: fly to above the pad at the current height (never
  below the approach height), nose along the arrow.
- DESCEND: lower the set-point only while centred within an acceptance radius
  that widens with height; off-centre beyond a hold radius, hold height.
- FINAL: below the final-approach height, hold that height over the deck
  (the flight core adds the deck's heave rate to the climb command), wait
  until centred, still and sure, and commit when the deck's heave predicted
  for the moment of contact is calm; the committed descent is flown on the
  PID and sends land just above the deck (drifting off-centre on the way
  down sends it back up to commit again).
- LANDED: the drone reports it is down (or the confirmation time passed).
- GO_AROUND: the estimate too uncertain or the drone left the cone above the
  pad — climb (up to a bounded height), then approach again (or search).
  A pad briefly out of view is ridden out on the EKF's prediction while its
  std allows; there is no fixed lost-timeout.
- ABORT: landing abandoned (operator, or battery low → land here — over the
  deck; over the water it first follows the pad estimate back over it, for a
  bounded time). It lands on a guided descent, onto the pad when sure of it.
- FALLBACK: too many go-arounds or the search timed out. Fly back over the
  pad's estimated position and hold there at a safe height while the
  estimate is sure enough (the pad back in view keeps it so); when it is
  not, fly a bounded spiral about that position. Centred over a sure
  estimate it lands on the pad; after ``fallback_timeout_s`` it lands in any
  case (PX4's precision-landing fallback) once it is over the deck. Never an
  open-ended hover: over the water the drone's own optical-flow hover holds
  still over the *sea* and the ship sails away; the EKF's estimate sails on
  with the ship.
"""

from __future__ import annotations

import math

import numpy as np

from daemon.control.guidance import Guidance, Transition
from daemon.control.landing_approach import Approach
from daemon.control.landing_geometry import LandingGeometry
from daemon.control.landing_paths import DeckSetpoints, SetpointRamp, Spiral
from daemon.control.landing_recovery import Recovery
from daemon.control.landing_touchdown import Touchdown
from daemon.control.landing_types import TERMINAL, LandingInputs, Phase
from daemon.control.settings import LandingSettings
from estimation.compare_text import compared
from estimation.fused import EstimateSource, FusedEstimate

__all__ = ["TERMINAL", "AutonomousLanding", "LandingInputs", "Phase"]


class AutonomousLanding:
    """The phase machine: which phase flies, the entries into phases with their reasons, and what every phase
    shares (the fresh-fix count, the set-point shapes, the safety geometry).

    Each phase is flown by one part — :class:`Approach` (HORIZONTAL_APPROACH,
    DESCEND), :class:`Touchdown` (FINAL and the committed descent) and
    :class:`Recovery` (SEARCH, GO_AROUND, ABORT, FALLBACK) — which hands over
    by :meth:`switch`: the new phase is flown on the same tick.
    """

    name = "autonomous"

    def __init__(self, settings: LandingSettings) -> None:
        self.settings = settings
        self.phase: Phase | None = None
        self.transitions: list[Transition] = []
        self.entered_at = 0.0  # when the current phase was entered
        self.fresh_fixes = 0  # consecutive ticks with a newer vision fix in the estimate
        self._last_fix_time = -math.inf
        self.last_tick: float | None = None
        self.geometry = LandingGeometry(settings)
        self.setpoints = DeckSetpoints()
        self.ramp = SetpointRamp()  # the approach's and the fallback's hold
        self.spiral = Spiral(settings)  # the search's and the fallback's sweep
        self.approach = Approach(self, settings)
        self.touchdown = Touchdown(self, settings)
        self.recovery = Recovery(self, settings)

    @property
    def committed(self) -> bool:
        return self.touchdown.committed

    @property
    def finished(self) -> bool:
        return self.phase in TERMINAL

    def acceptance_radius(self, height: float) -> float:
        return self.geometry.acceptance_radius(height)

    def max_std(self, height: float, approach: bool = False) -> float:
        return self.geometry.max_std(height, approach)

    def inside_cone(self, position: np.ndarray) -> bool:
        return self.geometry.inside_cone(position)

    def enter(self, t: float, phase: Phase, reason: str) -> None:
        self.transitions.append(Transition(t, self.phase.value if self.phase else "IDLE", phase.value, reason))
        self.phase = phase
        self.entered_at = t
        self.approach.on_enter()
        self.touchdown.on_enter(t, phase)
        self.recovery.on_enter(t, phase)
        if phase in (Phase.HORIZONTAL_APPROACH, Phase.FALLBACK, Phase.ABORT):
            self.ramp.reset()
        if phase in (Phase.SEARCH, Phase.FALLBACK, Phase.ABORT):
            self.spiral.reset()

    def switch(self, t: float, phase: Phase, reason: str, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        """Enter ``phase`` and fly it on this same tick."""
        self.enter(t, phase, reason)
        return self.run(t, estimate, inputs)

    def start(self, t: float, estimate: FusedEstimate | None) -> None:
        if estimate is not None and estimate.source is EstimateSource.VISION:
            self.approach.begin(t, estimate, "landing started with the pad in view")
        elif estimate is not None and estimate.horizontal_std <= self.max_std(float(estimate.position[2]), approach=True):
            # The pad just out of view (the wind swung the camera away): fly to it on the prediction.
            reason = f"landing started on the estimate (std {estimate.horizontal_std:.2f} m, pad out of view {estimate.vision_age_s:.1f} s)"
            self.approach.begin(t, estimate, reason)
        else:
            self.enter(t, Phase.SEARCH, "landing started without a fresh vision fix")

    def abort(self, t: float, reason: str) -> None:
        if self.phase not in TERMINAL:
            self.enter(t, Phase.ABORT, reason)

    def step(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs = LandingInputs()) -> Guidance:
        s = self.settings
        if self.phase is None:
            self.start(t, estimate)
        self.setpoints.update(estimate)
        if estimate is not None and estimate.source is EstimateSource.VISION:
            fix_time = estimate.t - estimate.vision_age_s  # capture time of the newest fix in the estimate
            if fix_time > self._last_fix_time + 1e-9:
                self.fresh_fixes += 1
                self._last_fix_time = fix_time
        else:
            self.fresh_fixes = 0
        try:
            if self.committed:
                return self.touchdown.committed_descent(t, estimate, inputs)
            if self.phase not in TERMINAL and inputs.battery_percent is not None and inputs.battery_percent < s.battery_min_percent:
                battery, shown_limit = compared(inputs.battery_percent, s.battery_min_percent, 0)
                return self.recovery.land_here(t, estimate, f"battery {battery} % below {shown_limit} %")
            return self.run(t, estimate, inputs)
        finally:
            self.last_tick = t

    def run(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        """Fly the current phase."""
        handler = {
            Phase.SEARCH: self.recovery.search,
            Phase.HORIZONTAL_APPROACH: self.approach.approach,
            Phase.DESCEND: self.approach.descend,
            Phase.FINAL: self.touchdown.final,
            Phase.GO_AROUND: self.recovery.go_around,
            Phase.ABORT: self.recovery.abort_hold,
            Phase.FALLBACK: self.recovery.fallback,
            Phase.LANDED: lambda t, e, i: Guidance.hover(),
        }[self.phase]
        return handler(t, estimate, inputs)
