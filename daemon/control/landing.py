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
  deck; over the water it first follows the pad estimate back over it).
- FALLBACK: too many go-arounds or the search timed out. Fly back over the
  pad's estimated position and hold there at a safe height while the
  estimate is sure enough (the pad back in view keeps it so); when it is
  not, fly a bounded spiral about that position; after
  ``fallback_timeout_s`` land where the drone is (PX4's precision-landing
  fallback) once it is over the deck. Never an open-ended hover: over the
  water the drone's own optical-flow hover holds still over the *sea* and
  the ship sails away; the EKF's estimate sails on with the ship.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from daemon.control.guidance import Guidance, GuidanceKind, Transition
from daemon.control.pid import Move, Setpoint
from daemon.control.settings import LandingSettings
from estimation.compare_text import compared
from estimation.fused import EstimateSource, FusedEstimate
from estimation.heave import amplitude, contact_in, heave_in


class Phase(str, enum.Enum):
    SEARCH = "SEARCH"
    HORIZONTAL_APPROACH = "HORIZONTAL_APPROACH"
    DESCEND = "DESCEND"
    FINAL = "FINAL"
    LANDED = "LANDED"
    GO_AROUND = "GO_AROUND"
    ABORT = "ABORT"
    FALLBACK = "FALLBACK"


TERMINAL = frozenset({Phase.LANDED, Phase.ABORT, Phase.FALLBACK})


@dataclass(frozen=True, slots=True)
class LandingInputs:
    """Everything the state machine looks at on one tick besides the estimate."""

    battery_percent: float | None = None
    landed: bool = False  # the drone's own state says LANDED
    altitude: float | None = None  # body height over the surface by ultrasound (search climb, touchdown)
    local: FusedEstimate | None = None  # dead reckoning from where the search began, while the pad was never seen


class AutonomousLanding:
    name = "autonomous"

    def __init__(self, settings: LandingSettings) -> None:
        self.settings = settings
        self.phase: Phase | None = None
        self.transitions: list[Transition] = []
        self._entered = 0.0
        self._fresh_fixes = 0
        self._last_fix_time = -math.inf
        self._centred_since: float | None = None
        self._descent_z: float | None = None
        self._approach_z: float = settings.approach_height
        self._committed_at: float | None = None
        self._land_at: float | None = None  # when the land command went out
        self._touchdown_z = 0.0
        self._sinking = False  # the committed descent's last centimetres: centred at touchdown_height, sinking to contact
        self._land_when_over_deck: str | None = None  # ABORT: why we land, once back over the deck
        self._go_arounds = 0
        self._go_around_target: tuple[float, float, float] | None = None
        self._search_centre = np.zeros(2)
        self._search_started = 0.0
        self._fallback_z: float | None = None
        self._note_mode: str | None = None  # FALLBACK/ABORT behaviour ("hold", "search", ...): logged when it changes
        self._final_entered = 0.0
        self._last_setpoint = np.zeros(3)
        self._last_tick: float | None = None
        self._ramp_point: np.ndarray | None = None
        self._search_z: float | None = None
        self._spiral_started: float | None = None
        self._ramp_t: float | None = None
        self._ramp_origin = np.zeros(3)
        self._ramp_velocity = np.zeros(3)
        self._deck = (0.0, 0.0)  # the deck's heave and heave rate this tick: set-point heights are over its mean level

    # ---- bookkeeping -----------------------------------------------------------

    @property
    def committed(self) -> bool:
        return self._committed_at is not None

    @property
    def finished(self) -> bool:
        return self.phase in TERMINAL

    def _enter(self, t: float, phase: Phase, reason: str) -> None:
        self.transitions.append(Transition(t, self.phase.value if self.phase else "IDLE", phase.value, reason))
        self.phase = phase
        self._entered = t
        self._centred_since = None
        if phase is Phase.SEARCH:
            self._search_started = t
            self._search_z = None
            self._spiral_started = None
        if phase is Phase.FINAL:
            self._final_entered = t
        if phase is Phase.HORIZONTAL_APPROACH:
            self._ramp_point = None
        if phase in (Phase.FALLBACK, Phase.ABORT):
            self._ramp_point = None
            self._note_mode = None
            self._spiral_started = None

    def start(self, t: float, estimate: FusedEstimate | None) -> None:
        if estimate is not None and estimate.source is EstimateSource.VISION:
            self._approach_z = max(_height(estimate), self.settings.approach_height)
            self._enter(t, Phase.HORIZONTAL_APPROACH, "landing started with the pad in view")
        elif estimate is not None and estimate.horizontal_std <= self.max_std(float(estimate.position[2]), approach=True):
            # The pad just out of view (the wind swung the camera away): fly to it on the prediction.
            self._approach_z = max(_height(estimate), self.settings.approach_height)
            self._enter(t, Phase.HORIZONTAL_APPROACH, f"landing started on the estimate (std {estimate.horizontal_std:.2f} m, pad out of view {estimate.vision_age_s:.1f} s)")
        else:
            self._enter(t, Phase.SEARCH, "landing started without a fresh vision fix")

    def abort(self, t: float, reason: str) -> None:
        if self.phase not in TERMINAL:
            self._enter(t, Phase.ABORT, reason)

    def acceptance_radius(self, height: float) -> float:
        s = self.settings
        return s.acceptance_radius + s.acceptance_radius_per_m * max(height, 0.0)

    def max_std(self, height: float, approach: bool = False) -> float:
        """The horizontal std the landing tolerates at ``height``: the higher, the wider the view and the
        acceptance radius, so the longer a pad out of view can be flown on the prediction. Flying over to the
        pad (``approach``) only needs the pad to come back into the view's footprint, far wider up high."""
        s = self.settings
        per_m = s.approach_std_per_m if approach else s.max_horizontal_std_per_m
        return s.max_horizontal_std + per_m * max(height, 0.0)

    def inside_cone(self, position: np.ndarray) -> bool:
        s = self.settings
        radius = s.cone_min_radius + math.tan(math.radians(s.cone_half_angle_deg)) * max(float(position[2]), 0.0)
        return math.hypot(float(position[0]), float(position[1])) <= radius

    # ---- the tick --------------------------------------------------------------

    def step(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs = LandingInputs()) -> Guidance:
        s = self.settings
        if self.phase is None:
            self.start(t, estimate)
        self._deck = (0.0, 0.0) if estimate is None else (estimate.deck_heave, estimate.deck_heave_rate)
        if estimate is not None and estimate.source is EstimateSource.VISION:
            fix_time = estimate.t - estimate.vision_age_s  # capture time of the newest fix in the estimate
            if fix_time > self._last_fix_time + 1e-9:
                self._fresh_fixes += 1
                self._last_fix_time = fix_time
        else:
            self._fresh_fixes = 0
        if self.committed:
            return self._after_commit(t, estimate, inputs)
        if self.phase not in TERMINAL and inputs.battery_percent is not None and inputs.battery_percent < s.battery_min_percent:
            battery, shown_limit = compared(inputs.battery_percent, s.battery_min_percent, 0)
            return self._land_here(t, estimate, f"battery {battery} % below {shown_limit} %")
        try:
            return self._dispatch(t, estimate, inputs)
        finally:
            self._last_tick = t

    def _dispatch(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        handler = {
            Phase.SEARCH: self._search,
            Phase.HORIZONTAL_APPROACH: self._approach,
            Phase.DESCEND: self._descend,
            Phase.FINAL: self._final,
            Phase.GO_AROUND: self._go_around,
            Phase.ABORT: self._abort_hold,
            Phase.FALLBACK: self._fallback,
            Phase.LANDED: lambda t, e, i: Guidance.hover(),
        }[self.phase]
        return handler(t, estimate, inputs)

    def _unsafe_reason(self, estimate: FusedEstimate | None, approach: bool = False) -> str | None:
        """Why continuing is unsafe now, or None. A pad out of view is not by itself: the estimate's std says how
        long its prediction can be flown on. The cone is not checked on the ``approach``: approaching is how
        the drone gets into it."""
        s = self.settings
        if estimate is None:
            return "no pad estimate"
        limit = self.max_std(float(estimate.position[2]), approach)
        if estimate.horizontal_std > limit:
            age = "" if not math.isfinite(estimate.vision_age_s) else f", pad out of view {estimate.vision_age_s:.1f} s"
            std, shown_limit = compared(estimate.horizontal_std, limit)
            return f"estimate std {std} m above {shown_limit} m{age}"
        if not approach and not self.inside_cone(estimate.position):
            x, y, z = (float(v) for v in estimate.position)
            return f"outside the {s.cone_half_angle_deg:.0f}° cone above the pad at ({x:.2f}, {y:.2f}, {z:.2f}) m"
        return None

    def _begin_go_around(self, t: float, estimate: FusedEstimate | None, reason: str) -> Guidance:
        s = self.settings
        self._go_arounds += 1
        if self._go_arounds > s.max_go_arounds:
            self._enter(t, Phase.FALLBACK, f"{reason}; {s.max_go_arounds} go-arounds used up")
            return self._fallback(t, estimate, LandingInputs())
        base = estimate.position if estimate is not None else self._last_setpoint
        z = _height(estimate) if estimate is not None else float(base[2])
        target_z = max(z, min(z + s.go_around_climb, s.go_around_max_height), s.approach_height)
        self._go_around_target = (float(base[0]), float(base[1]), target_z)
        self._enter(t, Phase.GO_AROUND, reason)
        return self._setpoint(self._go_around_target)

    def _ramp(self, t: float, target: np.ndarray, speed: float) -> np.ndarray:
        """Move the set-point toward ``target`` at ``speed`` (no step commands: PX4-style smooth approach)."""
        if self._ramp_point is None or self._ramp_t is None:
            self._ramp_point = np.array(self._ramp_origin, dtype=float)
            self._ramp_t = t
        dt = max(0.0, min(t - self._ramp_t, 0.2))
        self._ramp_t = t
        offset = target - self._ramp_point
        distance = float(np.linalg.norm(offset))
        step = min(distance, speed * dt)
        direction = offset / distance if distance > 1e-9 else np.zeros(3)
        self._ramp_point = self._ramp_point + direction * step
        self._ramp_velocity = direction * speed if distance > speed * dt else np.zeros(3)
        return self._ramp_point

    def _setpoint(self, position: tuple[float, float, float], velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Guidance:
        """A set-point whose height is over the deck's *mean* level, as the controller's pad-frame set-point
        (height over the heaving deck now): the drone holds still in the swell instead of chasing it."""
        self._last_setpoint = np.array(position, dtype=float)
        heave, rate = self._deck
        x, y, z = position
        vx, vy, vz = velocity
        return Guidance.to(Setpoint((x, y, z - heave), 0.0, (vx, vy, vz - rate)))

    def _search(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s = self.settings
        if estimate is not None and self._fresh_fixes >= s.acquire_fixes and estimate.horizontal_std <= self.max_std(float(estimate.position[2])):
            self._approach_z = max(_height(estimate), s.approach_height)
            self._enter(t, Phase.HORIZONTAL_APPROACH, f"pad acquired ({self._fresh_fixes} consecutive fixes)")
            return self._approach(t, estimate, inputs)
        if t - self._search_started > s.search_timeout_s:
            self._enter(t, Phase.FALLBACK, f"pad not found within {s.search_timeout_s:.0f} s of searching")
            return self._fallback(t, estimate, inputs)
        local = estimate is None
        reference = estimate if estimate is not None else inputs.local
        if reference is None:
            climb = inputs.altitude is not None and inputs.altitude < s.search_height
            return Guidance.hover() if not climb else Guidance(GuidanceKind.MOVE, move=Move(0.0, 0.0, 0.5, 0.0))
        if self._spiral_started is None:
            self._spiral_started = t
        if self._search_z is None:
            self._search_z = max(s.search_height, _height(reference))
        # Climb first (a wider view), then an Archimedean spiral r = pitch · θ / 2π at constant path speed
        # about the pad's estimated position, or about where the search began when the pad was never seen.
        if _height(reference) < self._search_z - 0.3:
            self._spiral_started = t
        elapsed = t - self._spiral_started
        theta = math.sqrt(4.0 * math.pi * s.search_spiral_speed * elapsed / s.search_spiral_pitch) if elapsed > 0 else 0.0
        radius = s.search_spiral_pitch * theta / (2.0 * math.pi)
        if radius > s.search_max_radius:
            self._spiral_started = t
            radius = 0.0
        centre = np.zeros(2) if local else self._search_centre
        x = float(centre[0]) + radius * math.cos(theta)
        y = float(centre[1]) + radius * math.sin(theta)
        guidance = self._setpoint((x, y, self._search_z))
        return Guidance(GuidanceKind.SETPOINT, setpoint=guidance.setpoint, local=local, look=True)

    def _approach(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s = self.settings
        reason = self._unsafe_reason(estimate, approach=True)
        if reason is not None:
            return self._begin_go_around(t, estimate, reason)
        assert estimate is not None
        if self._ramp_point is None:
            self._ramp_origin = np.array([float(estimate.position[0]), float(estimate.position[1]), self._approach_z])
        z = self._approach_z
        target = self._ramp(t, np.array([0.0, 0.0, z]), s.approach_speed)
        offset = math.hypot(float(estimate.position[0]), float(estimate.position[1]))
        if offset <= self.acceptance_radius(float(estimate.position[2])):
            if self._centred_since is None:
                self._centred_since = t
            elif t - self._centred_since >= s.centred_time_s:
                self._descent_z = z
                self._enter(t, Phase.DESCEND, f"centred within {self.acceptance_radius(float(estimate.position[2])):.2f} m for {s.centred_time_s:.1f} s")
                return self._descend(t, estimate, inputs)
        else:
            self._centred_since = None
        return self._setpoint(tuple(float(v) for v in target), tuple(float(v) for v in self._ramp_velocity))

    def _descend(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s = self.settings
        reason = self._unsafe_reason(estimate)
        if reason is not None:
            return self._begin_go_around(t, estimate, reason)
        assert estimate is not None and self._descent_z is not None
        height = _height(estimate)
        final_z = self._final_z(estimate)
        offset = math.hypot(float(estimate.position[0]), float(estimate.position[1]))
        radius = self.acceptance_radius(float(estimate.position[2]))
        dt = 0.0 if self._last_tick is None else max(0.0, min(t - self._last_tick, 0.2))
        velocity = (0.0, 0.0, 0.0)
        if offset <= s.hold_radius_factor * radius:
            # Descend the set-point, but never run more than 0.5 m ahead of the drone.
            self._descent_z = max(min(self._descent_z - s.descent_speed * dt, self._descent_z), height - 0.5, final_z - 0.05)
            velocity = (0.0, 0.0, -s.descent_speed)
        if height <= final_z:
            self._enter(t, Phase.FINAL, f"down to the final-approach height, {s.final_height} m over the deck's crest ({final_z:.2f} m over its mean)")
            return self._final(t, estimate, inputs)
        return self._setpoint((0.0, 0.0, self._descent_z), velocity)

    def _final_z(self, estimate: FusedEstimate) -> float:
        """FINAL's hold: ``final_height`` over the crest of the swell (over its mean level: + the amplitude)."""
        return self.settings.final_height + amplitude(estimate.deck_heave, estimate.deck_heave_rate, estimate.deck_heave_period_s)

    def _final(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s = self.settings
        reason = self._unsafe_reason(estimate)
        if reason is not None:
            return self._begin_go_around(t, estimate, reason)
        assert estimate is not None
        offset = math.hypot(float(estimate.position[0]), float(estimate.position[1]))
        speed = math.hypot(float(estimate.velocity[0]), float(estimate.velocity[1]))
        sure = estimate.horizontal_std <= s.final_max_std
        final_z = self._final_z(estimate)
        # When, sinking from here at the committed descent's speed, the drone would meet the heaving deck, and how
        # fast the deck would be moving then: commit so that the touchdown falls in a calm moment of the swell.
        height, (heave, rate, period) = _height(estimate), (estimate.deck_heave, estimate.deck_heave_rate, estimate.deck_heave_period_s)
        horizon = (height + amplitude(heave, rate, period)) / s.final_descent_speed + 0.1  # the deck can be no lower
        contact = contact_in(height, s.final_descent_speed, heave, rate, period, s.touchdown_height, horizon)
        rate_at_contact = heave_in(heave, rate, period, 0.0 if contact is None else contact)[1]
        calm_deck = abs(rate_at_contact) <= s.heave_rate_max
        waited = t - self._final_entered >= s.final_wait_max_s
        if offset <= s.final_radius and speed <= s.final_max_speed and sure and (calm_deck or waited):
            deck = "deck calm at contact" if calm_deck else f"deck never calm in {s.final_wait_max_s:.0f} s"
            self._committed_at = t
            self._touchdown_z = height
            self.transitions.append(
                Transition(
                    t,
                    Phase.FINAL.value,
                    Phase.FINAL.value,
                    f"commit: centred {offset:.3f} m, std {estimate.horizontal_std:.3f} m, speed {speed:.2f} m/s, "
                    f"heave rate {rate:+.2f} m/s now, {rate_at_contact:+.2f} m/s predicted at contact in {contact or 0.0:.1f} s ({deck})",
                )
            )
            return self._after_commit(t, estimate, inputs)
        return self._setpoint((0.0, 0.0, final_z))

    def _after_commit(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        """Committed: keep centring on the PID while descending, send land as the deck meets the drone.

        The drone's own landing descent holds position only by optical flow;
        flying the last decimetres ourselves keeps the vision-grade centring
        to touchdown. A lost fix here does not stop the descent (at this
        height the pad is too close to see whole; the EKF bridges the last
        fraction of a second), but a missing estimate sends land at once.
        The descent is steady in the world (the deck comes up to meet it at
        the calm moment the commit was timed for); at ``touchdown_height`` it
        holds until centred within ``touchdown_radius`` and still, then sinks
        onto the deck on the PID and sends land on contact (after the timeout
        it lands as it is). Drifting beyond ``recentre_radius`` while still
        above the touchdown height, or not being down by the timeout,
        un-commits: back up to the final height to commit again.
        """
        s = self.settings
        assert self._committed_at is not None
        if self._land_at is None:
            height = None if estimate is None else float(estimate.position[2])
            if height is not None and inputs.altitude is not None:
                height = min(height, inputs.altitude)  # the ultrasound is the better judge of the last centimetres
            offset = None if estimate is None else math.hypot(float(estimate.position[0]), float(estimate.position[1]))
            speed = None if estimate is None else math.hypot(float(estimate.velocity[0]), float(estimate.velocity[1]))
            # Down at touchdown_height (the set-point at its floor over the deck), centred and still: sink the last
            # centimetres on the PID, which holds the tilt the wind needs (the drone's own landing starts its hold
            # untrimmed and drifts), and land when the deck is against the drone. Not centred: hold there until it
            # is, or land as it is after the timeout. The set-point never down by the timeout: the deck got away
            # from the descent (the swell's timing was off): go back up and time it again.
            assert self._committed_at is not None
            touching = height is not None and height <= s.touchdown_contact_height
            timed_out = t - self._committed_at >= s.final_descent_timeout_s
            at_floor = estimate is not None and self._touchdown_z <= estimate.deck_heave + s.touchdown_height + 1e-6
            # Timed out with the set-point at the floor lands as it is only when the drone is down there too: a deck
            # falling away faster than the drone follows leaves it higher, and the drone's own untrimmed descent from
            # there drifts off the pad (0.49 m from 0.31 m up in a rough sea): that is the deck getting away.
            down = height is not None and height <= s.touchdown_height
            if height is None or touching or (timed_out and (at_floor or self._sinking) and down):
                self._land_at = t
                why = "no estimate" if height is None else f"height {height:.2f} m, centred {offset:.3f} m" + (", on the deck" if touching else ", timed out centring")
                self.transitions.append(Transition(t, Phase.FINAL.value, Phase.FINAL.value, f"touchdown: land command ({why})"))
                return Guidance.land()
            assert estimate is not None and offset is not None and speed is not None
            if timed_out:
                return self._uncommit(t, estimate, f"not down {s.final_descent_timeout_s:.0f} s after the commit (at {height:.2f} m): the deck got away")
            if offset > s.recentre_radius and not self._sinking:
                return self._uncommit(t, estimate, f"re-centring: {offset:.3f} m off-centre at {height:.2f} m")
            self._sinking = self._sinking or (at_floor and offset <= s.touchdown_radius and speed <= s.final_max_speed)
            dt = 0.0 if self._last_tick is None else max(0.0, min(t - self._last_tick, 0.2))
            # The floor over the deck as it is now: touchdown_height, or (sinking) a little into the deck.
            floor = estimate.deck_heave + (s.touchdown_contact_height - 0.05 if self._sinking else s.touchdown_height)
            sinking_to = self._touchdown_z - s.final_descent_speed * dt
            self._touchdown_z = max(sinking_to, floor)
            self._last_tick = t
            # At the floor the set-point moves with the deck (no sink rate left to feed forward into the climb).
            vz = -s.final_descent_speed if sinking_to > floor else estimate.deck_heave_rate
            return self._setpoint((0.0, 0.0, self._touchdown_z), (0.0, 0.0, vz))
        if self.phase is not Phase.LANDED and self.phase is not Phase.ABORT:
            if inputs.landed:
                self._enter(t, Phase.LANDED, "the drone reports it is landed")
            elif t - self._land_at >= s.landed_confirm_s:
                self._enter(t, Phase.LANDED, f"{s.landed_confirm_s:.0f} s since the land command")
        return Guidance.land()

    def _uncommit(self, t: float, estimate: FusedEstimate, why: str) -> Guidance:
        """Back from the committed descent to FINAL's hold, to commit again."""
        self._committed_at = None
        self._sinking = False
        final_z = self._final_z(estimate)
        self.transitions.append(Transition(t, Phase.FINAL.value, Phase.FINAL.value, f"{why}; back up to {final_z:.2f} m"))
        self._last_tick = t
        return self._setpoint((0.0, 0.0, final_z))

    def _go_around(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s = self.settings
        assert self._go_around_target is not None
        if estimate is not None and _height(estimate) >= self._go_around_target[2] - 0.15:
            if self._fresh_fixes >= s.acquire_fixes and estimate.horizontal_std <= self.max_std(float(estimate.position[2]), approach=True):
                self._approach_z = max(_height(estimate), s.approach_height)
                self._enter(t, Phase.HORIZONTAL_APPROACH, "climbed out and the pad is in view")
                return self._approach(t, estimate, inputs)
            self._search_centre = np.zeros(2)
            self._enter(t, Phase.SEARCH, "climbed out without the pad in view")
            return self._search(t, estimate, inputs)
        if t - self._entered > s.go_around_timeout_s:
            self._enter(t, Phase.FALLBACK, f"go-around climb did not complete in {s.go_around_timeout_s:.0f} s")
            return self._fallback(t, estimate, inputs)
        if estimate is None:
            return Guidance(GuidanceKind.MOVE, move=Move(0.0, 0.0, 0.5, 0.0))
        return self._setpoint(self._go_around_target)

    def _land_here(self, t: float, estimate: FusedEstimate | None, why: str) -> Guidance:
        """ABORT and land where the drone is — once it is over the deck; over the water (or unsure of it)
        follow the pad estimate back over the deck first."""
        self._enter(t, Phase.ABORT, f"{why}: landing where we are")
        self._land_when_over_deck = why
        return self._abort_hold(t, estimate, LandingInputs())

    def _abort_hold(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s = self.settings
        if self._land_when_over_deck is None:
            return Guidance.hover()  # the operator's abort: the flight core holds here in SETPOINT mode
        over = None if estimate is None else estimate.over_deck
        if over is None or over >= s.land_deck_probability:
            self._committed_at = self._land_at = t
            self._land_when_over_deck = None
            return Guidance.land()
        assert estimate is not None
        self._note(t, "to-deck", f"over the deck only with probability {over:.2f}: following the pad estimate back over it before landing")
        return self._setpoint((0.0, 0.0, max(_height(estimate), s.approach_height)))

    def _fallback(self, t: float, estimate: FusedEstimate | None, inputs: LandingInputs) -> Guidance:
        s = self.settings
        if t - self._entered >= s.fallback_timeout_s:
            return self._land_here(t, estimate, f"{s.fallback_timeout_s:.0f} s in FALLBACK without a landing")
        if estimate is None:
            self._note(t, "hover", "no pad estimate at all: the drone's own hover until the timeout lands it")
            return Guidance.hover()
        if self._fallback_z is None:
            self._fallback_z = min(max(_height(estimate), s.approach_height), s.search_height)
        if self._ramp_point is None:
            self._ramp_origin = np.array([float(estimate.position[0]), float(estimate.position[1]), self._fallback_z])
        std = estimate.horizontal_std
        if std <= s.fallback_max_std:
            self._note(t, "hold", f"holding over the pad estimate (std {std:.2f} m)")
            self._spiral_started = None
            target = self._ramp(t, np.array([0.0, 0.0, self._fallback_z]), s.approach_speed)
            return self._setpoint(tuple(float(v) for v in target), tuple(float(v) for v in self._ramp_velocity))
        # The estimate has drifted too far to hold on: sweep a bounded spiral about where the pad should be.
        shown_std, shown_limit = compared(std, s.fallback_max_std)
        self._note(t, "search", f"estimate std {shown_std} m above {shown_limit} m: bounded search about the pad estimate")
        if self._spiral_started is None:
            self._spiral_started = t
        elapsed = t - self._spiral_started
        theta = math.sqrt(4.0 * math.pi * s.search_spiral_speed * elapsed / s.search_spiral_pitch)
        radius = s.search_spiral_pitch * theta / (2.0 * math.pi)
        if radius > s.search_max_radius:
            self._spiral_started, theta, radius = t, 0.0, 0.0
        self._ramp_point = None
        self._ramp_origin = np.array([float(estimate.position[0]), float(estimate.position[1]), self._fallback_z])
        guidance = self._setpoint((radius * math.cos(theta), radius * math.sin(theta), self._fallback_z))
        return Guidance(GuidanceKind.SETPOINT, setpoint=guidance.setpoint, look=True)

    def _note(self, t: float, mode: str, reason: str) -> None:
        """Log FALLBACK's and ABORT's own changes of behaviour (hold / search / hover / back to the deck),
        once each time it changes.

        The first choice is added to the reason of the entry into the phase
        (made in the same tick, before anyone has read it): one line says why
        and what now.
        """
        if mode == self._note_mode:
            return
        assert self.phase is not None
        first = self._note_mode is None and self.transitions and self.transitions[-1].to_state == self.phase.value
        self._note_mode = mode
        if first:
            entry = self.transitions[-1]
            self.transitions[-1] = Transition(entry.t, entry.from_state, entry.to_state, f"{entry.reason}; {reason}")
        else:
            self.transitions.append(Transition(t, self.phase.value, self.phase.value, reason))


def _height(estimate: FusedEstimate) -> float:
    """The drone's height over the deck's mean level (the estimate's height is over the heaving deck now)."""
    return float(estimate.position[2]) + estimate.deck_heave
