"""SEARCH, GO_AROUND, ABORT and FALLBACK: finding the pad, climbing out of an unsafe approach, and giving up
without ever hovering open-ended over the water (the drone's optical-flow hold holds still over the *sea* while
the ship sails away; the EKF's estimate sails on with the ship).

- SEARCH climbs to the search height and flies a widening spiral about the
  pad's estimated position (or, the pad never seen, about where the search
  began, on dead reckoning) until the pad is seen in several fresh fixes.
- GO_AROUND climbs (up to a bounded height), then approaches again or searches.
- ABORT lands — once over the deck; over the water it first follows the pad
  estimate back over it (or, the estimate unsure, sweeps a bounded spiral about
  it) for ``abort_to_deck_timeout_s`` at most. The landing is a guided descent
  on the PID, onto the pad when the estimate is sure of it, else where the
  drone is, with the land command sent at ``touchdown_height``: the drone's own
  landing from height holds position by optical flow alone and drifts metres in
  a gust. The operator's abort just hovers.
- FALLBACK holds over the pad estimate while it is sure enough, else sweeps a
  bounded spiral about it; centred over a sure estimate it lands on the pad,
  and after ``fallback_timeout_s`` it lands in any case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from daemon.control.guidance import Guidance, GuidanceKind, Transition
from daemon.control.landing_geometry import height_over_mean
from daemon.control.landing_types import LandingInputs, Phase
from daemon.control.pid import Move
from daemon.control.settings import LandingSettings
from estimation.compare_text import compared
from estimation.fused import FusedEstimate

if TYPE_CHECKING:
    from daemon.control.landing import AutonomousLanding

_CLIMB = Move(0.0, 0.0, 0.5, 0.0)  # open-loop climb when there is nothing to close a loop on


@dataclass
class _GuidedDescent:
    """ABORT's landing: the pad-frame point it comes down over, its height set-point, and when it gives up."""

    target: tuple[float, float]
    z: float  # over the deck's mean level
    deadline: float


class Recovery:
    """The search's, the go-arounds' and the fallback's state."""

    def __init__(self, landing: AutonomousLanding, settings: LandingSettings) -> None:
        self._landing = landing
        self.settings = settings
        self._search_started = 0.0
        self._search_z: float | None = None
        self._go_arounds = 0
        self._go_around_target: tuple[float, float, float] | None = None
        self._fallback_z: float | None = None
        self._land_when_over_deck: str | None = None  # ABORT: why we land, once back over the deck
        self._descent: _GuidedDescent | None = None  # ABORT's landing, once begun
        self._centred_since: float | None = None  # FALLBACK: centred over a sure estimate since
        self._note_mode: str | None = None  # FALLBACK/ABORT behaviour ("hold", "search", ...): logged when it changes

    def on_enter(self, t: float, phase: Phase) -> None:
        if phase is Phase.SEARCH:
            self._search_started = t
            self._search_z = None
        if phase in (Phase.FALLBACK, Phase.ABORT):
            self._note_mode = None
            self._descent = None
            self._centred_since = None

    def _acquired(self, estimate: FusedEstimate, approach: bool = False) -> bool:
        """The pad seen in enough consecutive fresh fixes, and the estimate within ``max_std`` (``approach`` as there)."""
        landing = self._landing
        return landing.fresh_fixes >= self.settings.acquire_fixes and estimate.horizontal_std <= landing.geometry.max_std(float(estimate.position[2]), approach)

    def search(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s, landing = self.settings, self._landing
        if estimate is not None and self._acquired(estimate):
            landing.approach.begin(t, estimate, f"pad acquired ({landing.fresh_fixes} consecutive fixes)")
            return landing.run(t, estimate, inputs)
        if t - self._search_started > s.search_timeout_s:
            return landing.switch(t, Phase.FALLBACK, f"pad not found within {s.search_timeout_s:.0f} s of searching", estimate, inputs)
        local = estimate is None
        reference = estimate if estimate is not None else inputs.local
        if reference is None:
            climb = inputs.altitude is not None and inputs.altitude < s.search_height
            return Guidance.hover() if not climb else Guidance(GuidanceKind.MOVE, move=_CLIMB)
        landing.spiral.begin(t)
        if self._search_z is None:
            self._search_z = max(s.search_height, height_over_mean(reference))
        # Climb first (a wider view), then the spiral about the pad's estimated position, or about where the
        # search began when the pad was never seen.
        if height_over_mean(reference) < self._search_z - 0.3:
            landing.spiral.restart(t)
        dx, dy = landing.spiral.offset(t)  # about the origin of the frame searched in: the pad's, or the search's start
        return landing.setpoints.to((dx, dy, self._search_z), local=local, look=True)

    def begin_go_around(self, t: float, estimate: FusedEstimate | None, reason: str) -> Guidance:
        """Climb out of an unsafe approach (FALLBACK once the go-arounds are used up)."""
        s, landing = self.settings, self._landing
        self._go_arounds += 1
        if self._go_arounds > s.max_go_arounds:
            return landing.switch(t, Phase.FALLBACK, f"{reason}; {s.max_go_arounds} go-arounds used up", estimate, LandingInputs())
        base = estimate.position if estimate is not None else landing.setpoints.last
        z = height_over_mean(estimate) if estimate is not None else float(base[2])
        target_z = max(z, min(z + s.go_around_climb, s.go_around_max_height), s.approach_height)
        self._go_around_target = (float(base[0]), float(base[1]), target_z)
        landing.enter(t, Phase.GO_AROUND, reason)
        return landing.setpoints.to(self._go_around_target)

    def go_around(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s, landing = self.settings, self._landing
        assert self._go_around_target is not None
        if estimate is not None and height_over_mean(estimate) >= self._go_around_target[2] - 0.15:
            if self._acquired(estimate, approach=True):
                landing.approach.begin(t, estimate, "climbed out and the pad is in view")
                return landing.run(t, estimate, inputs)
            return landing.switch(t, Phase.SEARCH, "climbed out without the pad in view", estimate, inputs)
        if t - landing.entered_at > s.go_around_timeout_s:
            return landing.switch(t, Phase.FALLBACK, f"go-around climb did not complete in {s.go_around_timeout_s:.0f} s", estimate, inputs)
        if estimate is None:
            return Guidance(GuidanceKind.MOVE, move=_CLIMB)
        return landing.setpoints.to(self._go_around_target)

    def land_here(self, t: float, estimate: FusedEstimate | None, why: str) -> Guidance:
        """ABORT and land — once over the deck; over the water (or unsure of it) follow the pad estimate back over
        the deck first."""
        self._landing.enter(t, Phase.ABORT, f"{why}: landing")
        self._land_when_over_deck = why
        return self.abort_hold(t, estimate, LandingInputs())

    def abort_hold(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s, landing = self.settings, self._landing
        if self._land_when_over_deck is None:
            return Guidance.hover()  # the operator's abort: the flight core holds here in SETPOINT mode
        if estimate is None:
            self._land_when_over_deck = None
            return landing.touchdown.land_now(t)  # nothing to fly a descent on: the drone's own landing
        over = estimate.over_deck
        searching_for = t - landing.entered_at
        if self._descent is None and over is not None and over < s.land_deck_probability and searching_for < s.abort_to_deck_timeout_s:
            return self._to_deck(t, estimate, over)
        if self._descent is None:
            self._descent = self._begin_descent(t, estimate, over)
        return self._guided_descent(t, estimate, inputs)

    def _to_deck(self, t: float, estimate: FusedEstimate, over: float) -> Guidance:
        """Over the deck only with probability ``over``: back over it on the pad estimate, or (unsure of it) a
        bounded spiral about it that finds the pad again."""
        s, landing = self.settings, self._landing
        z = max(height_over_mean(estimate), s.approach_height)
        std = estimate.horizontal_std
        if std <= s.fallback_max_std:
            self._note(t, "to-deck", f"over the deck only with probability {over:.2f}: following the pad estimate back over it before landing")
            landing.spiral.reset()
            return landing.setpoints.to((0.0, 0.0, z))
        shown_std, shown_limit = compared(std, s.fallback_max_std)
        self._note(t, "to-deck search", f"over the deck only with probability {over:.2f} and the estimate std {shown_std} m above {shown_limit} m: bounded search about the pad estimate")
        return self._sweep(t, z)

    def _begin_descent(self, t: float, estimate: FusedEstimate, over: float | None) -> _GuidedDescent:
        s, landing = self.settings, self._landing
        height = height_over_mean(estimate)
        sure = estimate.horizontal_std <= landing.geometry.max_std(float(estimate.position[2]))
        target = (0.0, 0.0) if sure else (float(estimate.position[0]), float(estimate.position[1]))
        where = f"onto the pad (std {estimate.horizontal_std:.2f} m)" if sure else f"where we are (std {estimate.horizontal_std:.2f} m: not sure of the pad)"
        unsure_deck = "" if over is None or over >= s.land_deck_probability else f", over the deck only with probability {over:.2f} after {s.abort_to_deck_timeout_s:.0f} s"
        self._note(t, "descent", f"guided descent {where}{unsure_deck}")
        return _GuidedDescent(target, height, t + height / s.descent_speed + s.abort_descent_slack_s)

    def _guided_descent(self, t: float, estimate: FusedEstimate, inputs: LandingInputs) -> Guidance:
        """Down on the PID over the descent's target (held, as DESCEND does, while off it), land at
        ``touchdown_height`` — or, not down by the descent's deadline, the drone's own landing from there."""
        s, landing = self.settings, self._landing
        descent = self._descent
        assert descent is not None
        height = float(estimate.position[2])
        if inputs.altitude is not None:
            height = min(height, inputs.altitude)  # the ultrasound is the better judge of the last centimetres
        if height <= s.touchdown_height or t >= descent.deadline:
            self._land_when_over_deck = None
            why = f"down at {height:.2f} m" if height <= s.touchdown_height else f"not down by the descent's deadline (at {height:.2f} m)"
            self._note(t, "land", f"land command ({why})")
            return landing.touchdown.land_now(t)
        offset = math.hypot(float(estimate.position[0]) - descent.target[0], float(estimate.position[1]) - descent.target[1])
        dt = 0.0 if landing.last_tick is None else max(0.0, min(t - landing.last_tick, 0.2))
        velocity = 0.0
        if offset <= s.hold_radius_factor * landing.geometry.acceptance_radius(height):
            floor = estimate.deck_heave + s.touchdown_height - 0.05  # a little into the floor: the land command goes out on the way
            descent.z = max(descent.z - s.descent_speed * dt, height_over_mean(estimate) - 0.5, floor)  # never 0.5 m ahead of the drone
            velocity = -s.descent_speed
        return landing.setpoints.to((descent.target[0], descent.target[1], descent.z), (0.0, 0.0, velocity))

    def fallback(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s, landing = self.settings, self._landing
        if t - landing.entered_at >= s.fallback_timeout_s:
            return self.land_here(t, estimate, f"{s.fallback_timeout_s:.0f} s in FALLBACK without a landing")
        if estimate is None:
            self._note(t, "hover", "no pad estimate at all: the drone's own hover until the timeout lands it")
            return Guidance.hover()
        if self._fallback_z is None:
            self._fallback_z = min(max(height_over_mean(estimate), s.approach_height), s.search_height)
        std = estimate.horizontal_std
        if std <= s.fallback_max_std:
            self._note(t, "hold", f"holding over the pad estimate (std {std:.2f} m)")
            landing.spiral.reset()
            if self._centred_over_sure_pad(t, estimate):
                return self.land_here(t, estimate, f"centred over a sure pad estimate in FALLBACK for {s.centred_time_s:.1f} s")
            start = np.array([float(estimate.position[0]), float(estimate.position[1]), self._fallback_z])
            target = landing.ramp.toward(t, start, np.array([0.0, 0.0, self._fallback_z]), s.approach_speed)
            return landing.setpoints.to(tuple(float(v) for v in target), tuple(float(v) for v in landing.ramp.velocity))
        # The estimate has drifted too far to hold on: sweep a bounded spiral about where the pad should be.
        self._centred_since = None
        shown_std, shown_limit = compared(std, s.fallback_max_std)
        self._note(t, "search", f"estimate std {shown_std} m above {shown_limit} m: bounded search about the pad estimate")
        landing.ramp.reset()
        return self._sweep(t, self._fallback_z)

    def _sweep(self, t: float, z: float) -> Guidance:
        """FALLBACK's and ABORT's bounded spiral about the pad estimate, at height ``z``, looking ahead."""
        landing = self._landing
        landing.spiral.begin(t)
        dx, dy = landing.spiral.offset(t)
        return landing.setpoints.to((dx, dy, z), look=True)

    def _centred_over_sure_pad(self, t: float, estimate: FusedEstimate) -> bool:
        """FALLBACK's hold centred (within the acceptance radius) over an estimate sure enough to descend on, for
        ``centred_time_s``: the pad is right below, and waiting out the timeout only gives the gusts more time."""
        landing, height = self._landing, float(estimate.position[2])
        centred = math.hypot(float(estimate.position[0]), float(estimate.position[1])) <= landing.geometry.acceptance_radius(height)
        if not (centred and estimate.horizontal_std <= landing.geometry.max_std(height)):
            self._centred_since = None
            return False
        if self._centred_since is None:
            self._centred_since = t
        return t - self._centred_since >= self.settings.centred_time_s

    def _note(self, t: float, mode: str, reason: str) -> None:
        """Log FALLBACK's and ABORT's own changes of behaviour (hold / search / hover / back to the deck),
        once each time it changes.

        The first choice is added to the reason of the entry into the phase
        (made in the same tick, before anyone has read it): one line says why
        and what now.
        """
        if mode == self._note_mode:
            return
        landing = self._landing
        assert landing.phase is not None
        transitions = landing.transitions
        first = self._note_mode is None and transitions and transitions[-1].to_state == landing.phase.value
        self._note_mode = mode
        if first:
            entry = transitions[-1]
            transitions[-1] = Transition(entry.t, entry.from_state, entry.to_state, f"{entry.reason}; {reason}")
        else:
            transitions.append(Transition(t, landing.phase.value, landing.phase.value, reason))
