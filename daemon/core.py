"""The flight core: estimation, control, planners and safety, with no I/O and no clock.

:class:`FlightCore` is deterministic: everything it knows arrives through
``on_navdata(nav, t)``, ``on_vision(result, t)`` and the operator commands,
and everything it wants done leaves through ``tick(t) -> Actions``. Time is
whatever the caller says it is, so the same code flies the drone from the
asyncio runtime (monotonic clock), replays a recording, and runs the
lock-step landing evaluation many times faster than real time.

Safety rules live here, driven only by timestamps, and apply whatever the
mode: navdata silent 0.5 s → hover, 3 s → land; battery low → land; in
MANUAL the pad out of sight (dead-man) → hover; vision lost during a
descent → the landing planner goes around or holds, never a blind touchdown.
Emergency overrides everything and is returned at once by :meth:`emergency`
so the runtime can put it on the wire without waiting for a tick.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from daemon.control.guidance import Guidance, GuidanceKind
from daemon.control.landing import AutonomousLanding, LandingInputs
from daemon.control.pid import Move, PositionController, Setpoint, clamp_setpoint, validate_setpoint
from daemon.control.thesis_planner import ThesisPlanner
from daemon.control.view import CameraView, ViewKeeper
from daemon.interface import CommandRejected, Mode, SetPointOutOfRange
from daemon.settings import Settings
from drivers.ardrone2.navdata import CtrlState, DroneState, Navdata
from estimation.baseline import BaselineEstimator
from estimation.compare_text import compared
from estimation.dead_reckoning import DeadReckoning
from estimation.ekf import PadEkf
from estimation.frames import rot_z, wrap_angle
from estimation.fused import AmbiguousFix, EstimateSource, FusedEstimate, InertialSample, VisionFix, VisionObservation
from estimation.vision_types import PoseEstimate, VisionResult

PlannerName = Literal["autonomous", "thesis"]
_AIRBORNE = {CtrlState.FLYING, CtrlState.HOVERING, CtrlState.TAKEOFF, CtrlState.GOTOFIX, CtrlState.LANDING}


@dataclass(frozen=True, slots=True)
class Actions:
    """What the runtime should send after one tick (or one command).

    One-shot commands (``emergency``, ``takeoff``, ``land``) are true only on
    the tick they are decided; ``move`` or ``hover`` says what the continuous
    PCMD stream should carry until the next tick.
    """

    emergency: bool = False
    takeoff: bool = False
    land: bool = False
    move: Move | None = None
    hover: bool = False
    reasons: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class CoreTransition:
    """A mode, planner or safety change with its reason (``kind`` says which)."""

    t: float
    kind: Literal["mode", "planner", "safety"]
    from_state: str
    to_state: str
    reason: str

    def as_dict(self) -> dict:
        return {"t": self.t, "kind": self.kind, "from": self.from_state, "to": self.to_state, "reason": self.reason}


@dataclass(frozen=True, slots=True)
class CoreSnapshot:
    """Everything the runtime and console publish about the flight logic at one instant."""

    t: float
    mode: Mode
    planner: str | None
    phase: str
    flying: bool
    fused: FusedEstimate | None
    baseline: FusedEstimate | None
    vision: dict[str, PoseEstimate]
    setpoint: Setpoint | None
    transitions: tuple[CoreTransition, ...]
    warnings: tuple[str, ...]
    battery_percent: float | None
    navdata_age_s: float | None
    vision_age_s: float | None
    last_actions: Actions = field(default_factory=Actions)


class FlightCore:
    """Deterministic flight logic; see the module docstring for the contract."""

    def __init__(self, settings: Settings, estimator: Literal["ekf", "baseline"] = "ekf") -> None:
        self.settings = settings
        self.estimator = estimator
        self.ekf = PadEkf(settings.ekf, settings.deck)
        self.baseline = BaselineEstimator(settings.filter)
        # Dead reckoning in a local frame anchored where a search began, for searching before the pad was ever seen.
        self._search_dr = DeadReckoning(settings.filter.dead_reckoning)
        self.controller = PositionController(settings.control)  # thesis Table 4.2
        self.landing_controller = PositionController(settings.control.autonomous)
        landing = settings.landing
        self._view_frame = "pad"  # the frame the view keeper's steady tilt is in: "pad", or "search" (local)
        self._frame_turn = 0.0  # the EKF's frame_turn the controllers and the view keeper have followed
        self.view_keeper = ViewKeeper(
            CameraView.of(settings.camera(settings.vision.camera)),
            settings.driver.drone_config.euler_angle_max,
            settings.pad.disc_radius,
            math.radians(landing.view_margin_deg),
            landing.view_tilt_time_s,
            math.radians(landing.view_yaw_min_tilt_deg),
            math.radians(landing.view_yaw_rate_deg_s),
        )
        self.mode: Mode = Mode.MANUAL
        self.planner: AutonomousLanding | ThesisPlanner | None = None
        self.setpoint: Setpoint | None = None
        self.transitions: list[CoreTransition] = []
        self._planner_seen = 0
        self._nav: InertialSample | None = None
        self._nav_t: float | None = None
        self._ctrl_state: CtrlState | int | None = None
        self._drone_state = DroneState(0)
        self._battery: float | None = None
        self._vision: dict[str, PoseEstimate] = {}
        self._vision_capture_t: float | None = None
        self._sticks = (0.0, 0.0, 0.0, 0.0)
        self._sticks_t: float | None = None
        self._external: tuple[float, float, float, float] | None = None
        self._external_until = -math.inf
        self._pending: dict[str, str] = {}  # one-shot command → reason
        self._safety: str | None = None  # the active safety rule, e.g. "hover: navdata lost" (no figures: compared per tick)
        self._land_sent = False
        self._last_tick: float | None = None
        self._last_actions = Actions()
        self._warnings: tuple[str, ...] = ()
        self.navdata_ignored = 0
        self._attitudes: deque[tuple[float, float, float]] = deque(maxlen=64)
        self.vision_rejected = 0

    # ---- inputs ----------------------------------------------------------------

    def on_navdata(self, nav: Navdata, t: float) -> None:
        """Feed one parsed navdata packet received at ``t``; packets without the demo option only refresh the link."""
        self._nav_t = t
        self._drone_state = nav.state
        if nav.battery_percent is not None:
            self._battery = float(nav.battery_percent)
        if nav.ctrl_state is not None:
            self._ctrl_state = nav.ctrl_state
        if nav.flu is None:
            self.navdata_ignored += 1
            return
        f = nav.flu
        # The ultrasound reads 0 standing on the deck; the body origin is then altitude_offset above it.
        # When it is deaf (out of range) the drone reports its barometer instead: not a height over the deck.
        deaf = bool(nav.state & DroneState.ULTRASOUND_DEAF)
        altitude = None if deaf or not math.isfinite(f.altitude) else f.altitude + self.settings.ekf.altitude_offset
        try:
            sample = InertialSample(t=t, roll=f.roll, pitch=f.pitch, yaw=f.yaw, velocity=np.array([f.vx, f.vy, f.vz]), altitude=altitude)
        except ValueError:
            self.navdata_ignored += 1
            return
        self._nav = sample
        self._attitudes.append((t, f.roll, f.pitch))
        standstill = self._ctrl_state == CtrlState.LANDED
        self.ekf.on_navdata(sample)
        self.baseline.on_navdata(sample, standstill=standstill)
        self._search_dr.update(sample)

    def on_vision(self, result: VisionResult, t: float) -> None:
        """Feed one vision result that arrived at ``t``.

        ``result.estimate.timestamp`` is the frame's reception time; the
        configured video latency is subtracted to get the capture time the
        EKF applies the fix at.
        """
        self._vision = {name: est for name, est in result.per_method.items() if est is not None}
        estimate = result.estimate
        if estimate is None:
            return
        capture_t = float(estimate.timestamp) - self.settings.ekf.video_latency_s
        try:
            fix = estimate.observation(capture_t)
        except ValueError:
            self.vision_rejected += 1
            return
        if self.ekf.on_vision(fix):
            self._vision_capture_t = capture_t if self._vision_capture_t is None else max(self._vision_capture_t, capture_t)
        baseline_fix = self._baseline_fix(fix)
        if baseline_fix is not None:
            self.baseline.on_vision(baseline_fix)
        self._follow_frame_turn()

    def _baseline_fix(self, fix: VisionObservation) -> VisionFix | None:
        """The thesis baseline takes pad-frame positions only: an ambiguous fix by the half-turn nearest its own
        yaw (none before it has one), a relative fix not at all (it has no yaw to turn it with)."""
        if isinstance(fix, VisionFix):
            return fix
        if isinstance(fix, AmbiguousFix):
            own = self.baseline.estimate(fix.t)
            if own is None:
                return None
            return min(fix.hypotheses, key=lambda h: abs(wrap_angle(float(h.yaw) - own.yaw)))
        return None

    def _follow_frame_turn(self) -> None:
        """The EKF restarted on vision with a turned pad frame: the controllers' integrals and the view keeper's
        steady tilt and yaw are pad-frame quantities; turned with it, a restart does not spin the drone round."""
        turn = wrap_angle(self.ekf.frame_turn - self._frame_turn)
        if turn:
            self._frame_turn = self.ekf.frame_turn
            for controller in (self.controller, self.landing_controller):
                controller.turn_frame(turn)
            if self._view_frame == "pad":
                self.view_keeper.turn_frame(turn)

    def attitude_at(self, t: float) -> tuple[float, float] | None:
        """Navdata (roll, pitch) nearest to ``t`` — e.g. an image's capture time, for the vision's tilt compensation."""
        if not self._attitudes:
            return None
        _, roll, pitch = min(self._attitudes, key=lambda sample: abs(sample[0] - t))
        return roll, pitch

    # ---- operator commands -------------------------------------------------------

    def takeoff(self, t: float | None = None) -> None:
        if self.mode is Mode.EMERGENCY:
            self._set_mode(t, Mode.MANUAL, "take-off after emergency")
        if self._battery is not None and self._battery < self.settings.safety.battery_land_percent:
            battery, limit = compared(self._battery, self.settings.safety.battery_land_percent, 0)
            raise CommandRejected(f"battery {battery} % is below {limit} %: no take-off")
        if self.mode is Mode.AUTOLAND:
            self._set_mode(t, Mode.MANUAL, "take-off ends the landing")  # a finished planner would land again
        self._land_sent = False
        self._pending["takeoff"] = "operator take-off"

    def land(self, t: float | None = None) -> None:
        if self.mode is Mode.AUTOLAND:
            self.abort_landing(t, "operator land command")
        self._pending["land"] = "operator land"

    def start_landing(self, planner: PlannerName = "autonomous", t: float | None = None) -> None:
        if self.mode is Mode.EMERGENCY:
            raise CommandRejected("in EMERGENCY: take off again first")
        if planner == "autonomous":
            self.planner = AutonomousLanding(self.settings.landing)
        elif planner == "thesis":
            self.planner = ThesisPlanner(self.settings.planner)
        else:
            raise CommandRejected(f"unknown planner {planner!r}; use 'autonomous' or 'thesis'")
        self._planner_seen = 0
        self._land_sent = False
        self._search_dr = DeadReckoning(self.settings.filter.dead_reckoning)  # a new search starts from here
        self.controller.reset()
        self.landing_controller.reset()
        self.view_keeper.reset()
        self._set_mode(t, Mode.AUTOLAND, f"{planner} landing started")

    def abort_landing(self, t: float | None = None, reason: str = "operator abort") -> None:
        if self.mode is not Mode.AUTOLAND or self.planner is None:
            raise CommandRejected("no landing in progress")
        if isinstance(self.planner, AutonomousLanding):
            self.planner.abort(self._now(t), reason)
            self._collect_planner_transitions()
        else:
            self._log(t, "planner", self.planner.state, "ABORT", reason)
        self._set_mode(t, Mode.SETPOINT, reason)
        self.setpoint = self._hold_here()

    def emergency(self, t: float | None = None) -> Actions:
        """Cut the motors: returns the actions to send *now*; every later tick sends nothing else."""
        self._set_mode(t, Mode.EMERGENCY, "emergency stop")
        self._pending.clear()
        self._last_actions = Actions(emergency=True, reasons=("emergency stop",))
        return self._last_actions

    def set_mode(self, mode: Mode, t: float | None = None) -> None:
        if mode is Mode.EMERGENCY:
            self.emergency(t)
            return
        if mode is Mode.AUTOLAND:
            self.start_landing("autonomous", t)
            return
        if self.mode is Mode.EMERGENCY:
            raise CommandRejected("in EMERGENCY: take off again first")
        if mode is Mode.SETPOINT and self.setpoint is None:
            self.setpoint = self._hold_here()
        self._set_mode(t, mode, "operator")

    def set_setpoint(self, position: tuple[float, float, float], yaw: float = 0.0, t: float | None = None) -> Setpoint:
        """Validate against the configured limits (raises :class:`SetPointOutOfRange` naming the axis)."""
        setpoint = validate_setpoint(Setpoint(tuple(float(v) for v in position), float(yaw)), self.settings.control)
        self.setpoint = setpoint
        if self.mode in (Mode.MANUAL, Mode.EXTERNAL):
            self._set_mode(t, Mode.SETPOINT, "set-point given")
        return setpoint

    def manual_sticks(self, x: float, y: float, z: float, yaw: float, t: float) -> None:
        """Stick positions in [-1, 1]: x forward, y left, z up, yaw counter-clockwise."""
        values = (x, y, z, yaw)
        for name, value in zip(("x", "y", "z", "yaw"), values):
            if not (math.isfinite(value) and -1.0 <= value <= 1.0):
                raise CommandRejected(f"stick {name}={value!r} outside [-1, 1]")
        self._sticks = values
        self._sticks_t = t

    def external_velocity(self, vx: float, vy: float, vz: float, yaw_rate: float, hold_s: float, t: float) -> None:
        """An external controller's pad-frame velocity wish (m/s, rad/s), valid for ``hold_s``."""
        c = self.settings.control
        if self.mode is Mode.EMERGENCY:
            raise CommandRejected("in EMERGENCY: external commands refused")
        for name, value, limit in (("vx", vx, c.max_external_velocity), ("vy", vy, c.max_external_velocity), ("vz", vz, c.max_external_velocity), ("yaw_rate", yaw_rate, c.max_external_yaw_rate)):
            if not math.isfinite(value):
                raise CommandRejected(f"{name} is not a finite number")
            if abs(value) > limit:
                raise SetPointOutOfRange(name, value, -limit, limit)
        if not (math.isfinite(hold_s) and 0.0 < hold_s <= 2.0):
            raise CommandRejected(f"hold_s={hold_s!r} outside (0, 2] s")
        self._external = (vx, vy, vz, yaw_rate)
        self._external_until = t + min(hold_s, self.settings.safety.external_timeout_s)
        if self.mode is not Mode.EXTERNAL:
            if self.mode is Mode.AUTOLAND:
                raise CommandRejected("an automated landing is in progress: abort it first")
            self._set_mode(t, Mode.EXTERNAL, "external controller command")

    # ---- estimates -----------------------------------------------------------------

    def fused_estimate(self, t: float) -> FusedEstimate | None:
        return self.ekf.estimate(t)

    def baseline_estimate(self, t: float) -> FusedEstimate | None:
        return self.baseline.estimate(t)

    def control_estimate(self, t: float) -> FusedEstimate | None:
        """The estimate the controller flies on (EKF by default, the thesis chain on request)."""
        return self.ekf.estimate(t) if self.estimator == "ekf" else self.baseline.estimate(t)

    # ---- the tick ------------------------------------------------------------------

    def tick(self, t: float) -> Actions:
        """Decide what to send now. Never raises: a failure becomes a hover with its reason."""
        try:
            actions = self._tick(t)
        except Exception as error:  # the control loop must survive any single bad tick
            actions = Actions(hover=True, reasons=(f"flight core error, hovering: {type(error).__name__}: {error}",))
        self._last_tick = t
        self._last_actions = actions
        return actions

    def _tick(self, t: float) -> Actions:
        s = self.settings.safety
        reasons: list[str] = []
        if self.mode is Mode.EMERGENCY:
            return Actions(reasons=("emergency",))
        one_shot = dict(takeoff=False, land=False)
        if "takeoff" in self._pending:
            one_shot["takeoff"] = True
            reasons.append(self._pending.pop("takeoff"))
        if "land" in self._pending:
            one_shot["land"] = True
            self._land_sent = True
            reasons.append(self._pending.pop("land"))
        warnings: list[str] = []
        estimate = self.control_estimate(t)

        # Safety rules by timestamps, before any mode logic.
        nav_age = None if self._nav_t is None else t - self._nav_t
        override: str | None = None  # the text shown this tick (it may carry a growing age)...
        rule: str | None = None  # ...and the rule that produced it: only a change of rule is a transition
        if nav_age is not None and nav_age >= s.navdata_land_s:
            rule, override = "land: navdata lost", f"land: navdata lost {nav_age:.1f} s"
        elif nav_age is not None and nav_age >= s.navdata_hover_s:
            rule, override = "hover: navdata lost", f"hover: navdata lost {nav_age:.1f} s"
        elif self._battery is not None and self._battery < s.battery_land_percent and self.flying:
            battery, limit = compared(self._battery, s.battery_land_percent, 0)
            rule, override = "land: battery low", f"land: battery {battery} % below {limit} %"
        if rule != self._safety:
            self._log(t, "safety", self._safety or "OK", rule or "OK", override or "condition cleared")
            self._safety = rule
        if override is not None:
            warnings.append(override)
            self._warnings = tuple(warnings)
            if override.startswith("land"):
                if self.mode is Mode.AUTOLAND and isinstance(self.planner, AutonomousLanding) and not self.planner.committed:
                    self.planner.abort(t, override)
                    self._collect_planner_transitions()
                send_land = not self._land_sent
                self._land_sent = True
                return Actions(land=send_land or one_shot["land"], takeoff=False, hover=False, reasons=(*reasons, override))
            return Actions(hover=True, takeoff=one_shot["takeoff"], land=one_shot["land"], reasons=(*reasons, override))

        if self.mode is Mode.MANUAL:
            move, why = self._manual(t, warnings)
        elif self.mode is Mode.SETPOINT:
            move, why = self._setpoint_mode(t, estimate)
        elif self.mode is Mode.EXTERNAL:
            move, why = self._external_mode(t, estimate, warnings)
        else:
            move, why, land = self._autoland(t, estimate)
            if land and not self._land_sent:
                one_shot["land"] = True
                self._land_sent = True
        if why:
            reasons.append(why)
        self._warnings = tuple(warnings)
        if (not self.flying or self._land_sent) and not one_shot["takeoff"]:
            move = None  # on the deck, or landing: PCMD would do nothing useful; keep the link alive with hover
        return Actions(takeoff=one_shot["takeoff"], land=one_shot["land"], move=move, hover=move is None, reasons=tuple(reasons))

    def _manual(self, t: float, warnings: list[str]) -> tuple[Move | None, str]:
        s = self.settings.safety
        if self._sticks_t is None or t - self._sticks_t > s.manual_stick_timeout_s:
            return None, "manual: no stick input"
        vision_age = self._vision_age(t)
        if vision_age is None or vision_age > s.manual_vision_timeout_s:
            warnings.append("dead-man: pad out of sight in MANUAL → hover")
            return None, "manual: pad lost, hovering"
        x, y, z, yaw = self._sticks
        c = self.settings.control
        return Move(roll=-y * c.max_horizontal, pitch=x * c.max_horizontal, gaz=z * c.max_vertical, yaw=yaw * c.max_yaw_rate), ""

    def _setpoint_mode(self, t: float, estimate: FusedEstimate | None) -> tuple[Move | None, str]:
        c = self.settings.control
        if self.setpoint is None:
            self.setpoint = self._hold_here()
        if self._sticks_t is not None and t - self._sticks_t <= self.settings.safety.manual_stick_timeout_s and self._last_tick is not None:
            dt = min(max(t - self._last_tick, 0.0), 0.2)
            x, y, z, yaw = self._sticks
            sp = self.setpoint
            moved = np.array(sp.position) + np.array([x, y, z]) * c.stick_speed * dt
            self.setpoint = Setpoint(clamp_setpoint(moved, c), wrap_angle(sp.yaw + yaw * c.stick_yaw_rate * dt))
        if estimate is None or self.setpoint is None:
            return None, "set-point: no estimate, hovering"
        return self.controller.update(t, self.setpoint, estimate.position, estimate.velocity, estimate.yaw), ""

    def _external_mode(self, t: float, estimate: FusedEstimate | None, warnings: list[str]) -> tuple[Move | None, str]:
        if self._external is None or t > self._external_until:
            warnings.append("external controller silent → hover")
            return None, "external: command expired"
        if estimate is None:
            return None, "external: no estimate, hovering"
        s, c = self.settings.safety, self.settings.control
        wish = np.array(self._external[:3], dtype=float)
        # The set-point box is a geofence: no velocity component may push further out of it.
        lo, hi = np.array(c.setpoint_min), np.array(c.setpoint_max)
        wish[(estimate.position <= lo) & (wish < 0)] = 0.0
        wish[(estimate.position >= hi) & (wish > 0)] = 0.0
        error = wish - np.asarray(estimate.velocity, dtype=float)
        ux, uy = error[0] * s.external_gain, error[1] * s.external_gain
        c_yaw, s_yaw = math.cos(estimate.yaw), math.sin(estimate.yaw)
        forward, left = c_yaw * ux + s_yaw * uy, -s_yaw * ux + c_yaw * uy
        lim = c.max_horizontal
        scale = max(1.0, abs(forward) / lim, abs(left) / lim)
        gaz = max(-c.max_vertical, min(c.max_vertical, float(error[2]) * s.external_gain))
        yaw = max(-c.max_yaw_rate, min(c.max_yaw_rate, self._external[3] / max(c.stick_yaw_rate, 1e-6) * c.max_yaw_rate))
        return Move(roll=-left / scale, pitch=forward / scale, gaz=gaz, yaw=yaw), ""

    def _autoland(self, t: float, estimate: FusedEstimate | None) -> tuple[Move | None, str, bool]:
        assert self.planner is not None
        if isinstance(self.planner, AutonomousLanding):
            nav_landed = self._ctrl_state == CtrlState.LANDED
            local = self._search_estimate(t) if estimate is None else None
            inputs = LandingInputs(battery_percent=self._battery, landed=nav_landed, altitude=self._nav.altitude if self._nav else None, local=local)
            guidance = self.planner.step(t, estimate, inputs)
            if guidance.local:
                self._collect_planner_transitions()
                return self._follow(t, guidance, local)
        else:
            guidance = self.planner.step(t, estimate)
        self._collect_planner_transitions()
        return self._follow(t, guidance, estimate)

    def _search_estimate(self, t: float) -> FusedEstimate | None:
        """Dead reckoning from where the search began (x along the nose then), until the pad is first seen."""
        if self._nav is None:
            return None
        if not self._search_dr.initialised:
            self._search_dr.fix(self._nav.t, np.array([0.0, 0.0, self._nav.altitude or 0.0]), 0.0)
        state = self._search_dr.state()
        if state is None:
            return None
        velocity = rot_z(state.yaw) @ self._search_dr.corrected_velocity(self._nav.velocity)
        position = state.position.copy()
        if self._nav.altitude is not None:
            position[2] = self._nav.altitude  # the ultrasound is a direct height over the surface
        drift = (self.settings.filter.drift_std_per_s * state.since_fix_s) ** 2
        covariance = np.diag([drift, drift, 0.05**2, 0.1**2, 0.1**2, 0.1**2, 0.1**2])
        return FusedEstimate(t, position, velocity, state.yaw, covariance, EstimateSource.DEAD_RECKONING, math.inf)

    def _follow(self, t: float, guidance: Guidance, estimate: FusedEstimate | None) -> tuple[Move | None, str, bool]:
        if guidance.kind is GuidanceKind.LAND:
            return None, "planner: land", True
        if guidance.kind is GuidanceKind.HOVER:
            return None, "planner: hover", False
        if guidance.kind is GuidanceKind.MOVE:
            return guidance.move, "planner: open-loop move", False
        assert guidance.setpoint is not None
        sp = guidance.setpoint
        onto_deck = isinstance(self.planner, AutonomousLanding) and self.planner.committed
        self.setpoint = Setpoint(clamp_setpoint(np.array(sp.position), self.settings.control, 0.0 if onto_deck else None), sp.yaw, sp.velocity)
        if estimate is None:
            return None, "planner: no estimate, hovering", False
        if not isinstance(self.planner, AutonomousLanding):
            return self.controller.update(t, self.setpoint, estimate.position, estimate.velocity, estimate.yaw), "", False
        # Keep the pad in view: the nose across the steady tilt; searching, the body upwind of where the tilted camera
        # should look; the tilt bounded by the pad's place in the view (not known in the search's local frame).
        frame = "search" if guidance.local else "pad"
        if frame != self._view_frame:
            self.view_keeper.reset()  # its steady tilt and yaw are in the other frame
            self._view_frame = frame
        position = np.array(self.setpoint.position)
        if guidance.look:
            position[:2] += self.view_keeper.look_offset(float(estimate.position[2]))
        self.setpoint = Setpoint(clamp_setpoint(position, self.settings.control, 0.0 if onto_deck else None), self.view_keeper.yaw(t, estimate.yaw), self.setpoint.velocity)
        move = self.landing_controller.update(t, self.setpoint, estimate.position, estimate.velocity, estimate.yaw)
        if guidance.local:
            self.view_keeper.record(t, move, estimate.yaw)
        else:
            move = self.view_keeper.limit(t, move, estimate.position, estimate.yaw)
        return self._with_climb_feedforward(move, self.setpoint, estimate), "", False

    def _with_climb_feedforward(self, move: Move, setpoint: Setpoint, estimate: FusedEstimate) -> Move:
        """Gaz is a vertical-speed set-point: add the one the set-point asks for in the world — its own rate over
        the deck plus the deck's heave rate — instead of waiting for the height error to grow. The autonomous
        planner's heights are over the deck's mean level, so in a swell this is its own climb or sink only and
        the drone holds still while the deck heaves below it; the touchdown is timed for a calm moment."""
        vz_max = self.settings.driver.drone_config.vz_max
        gaz = max(-1.0, min(1.0, move.gaz + (setpoint.velocity[2] + estimate.deck_heave_rate) / vz_max))
        return Move(move.roll, move.pitch, gaz, move.yaw)

    # ---- snapshot & helpers ---------------------------------------------------------

    @property
    def flying(self) -> bool:
        if self._ctrl_state is None:
            return bool(self._drone_state & DroneState(1)) if self._drone_state else False
        try:
            return CtrlState(self._ctrl_state) in _AIRBORNE
        except ValueError:
            return False

    @property
    def phase(self) -> str:
        if self.mode is not Mode.AUTOLAND or self.planner is None:
            if isinstance(self.planner, AutonomousLanding) and self.planner.phase is not None and self.planner.finished:
                return self.planner.phase.value
            return "IDLE"
        if isinstance(self.planner, AutonomousLanding):
            return self.planner.phase.value if self.planner.phase else "IDLE"
        return self.planner.state

    def snapshot(self, t: float) -> CoreSnapshot:
        vision_age = self._vision_age(t)
        return CoreSnapshot(
            t=t,
            mode=self.mode,
            planner=None if self.planner is None else self.planner.name,
            phase=self.phase,
            flying=self.flying,
            fused=self.ekf.estimate(t),
            baseline=self.baseline.estimate(t),
            vision=dict(self._vision),
            setpoint=self.setpoint,
            transitions=tuple(self.transitions[-200:]),
            warnings=self._warnings,
            battery_percent=self._battery,
            navdata_age_s=None if self._nav_t is None else t - self._nav_t,
            vision_age_s=vision_age,
            last_actions=self._last_actions,
        )

    def _vision_age(self, t: float) -> float | None:
        return None if self._vision_capture_t is None else t - self._vision_capture_t

    def _hold_here(self) -> Setpoint | None:
        t = self._last_tick if self._last_tick is not None else (self._nav_t or 0.0)
        estimate = self.control_estimate(t)
        if estimate is None:
            return None
        return Setpoint(clamp_setpoint(estimate.position, self.settings.control), estimate.yaw)

    def _now(self, t: float | None) -> float:
        if t is not None:
            return t
        return self._last_tick if self._last_tick is not None else (self._nav_t or 0.0)

    def _set_mode(self, t: float | None, mode: Mode, reason: str) -> None:
        if mode is self.mode:
            return
        self._log(t, "mode", self.mode.value, mode.value, reason)
        self.mode = mode
        self.controller.reset()
        self.landing_controller.reset()

    def _log(self, t: float | None, kind: Literal["mode", "planner", "safety"], from_state: str, to_state: str, reason: str) -> None:
        self.transitions.append(CoreTransition(self._now(t), kind, from_state, to_state, reason))

    def _collect_planner_transitions(self) -> None:
        assert self.planner is not None
        new = self.planner.transitions[self._planner_seen :]
        self._planner_seen = len(self.planner.transitions)
        for tr in new:
            self.transitions.append(CoreTransition(tr.t, "planner", tr.from_state, tr.to_state, tr.reason))


__all__ = ["Actions", "CoreSnapshot", "CoreTransition", "FlightCore", "Mode", "EstimateSource"]
