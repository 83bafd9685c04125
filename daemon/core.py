"""The flight core: estimation, control, planners and safety, with no I/O and no clock.

:class:`FlightCore` is deterministic: everything it knows arrives through
``on_navdata(nav, t)``, ``on_vision(result, t)`` and the operator commands,
and everything it wants done leaves through ``tick(t) -> Actions``. Time is
whatever the caller says it is, so the same code flies the drone from the
asyncio runtime (monotonic clock), replays a recording, and runs the
lock-step landing evaluation many times faster than real time.

The safety rules (:mod:`daemon.flight.safety`) are driven only by
timestamps and apply whatever the mode: navdata silent 0.5 s → hover, 3 s →
land; battery low → land; in MANUAL the pad out of sight (dead-man) → hover;
vision lost during a descent → the landing planner goes around or holds,
never a blind touchdown. Emergency overrides everything and is returned at
once by :meth:`emergency` so the runtime can put it on the wire without
waiting for a tick. The parts the core is made of are in :mod:`daemon.flight`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from daemon.control.landing import AutonomousLanding
from daemon.control.pid import Move, PositionController, Setpoint, clamp_setpoint, validate_setpoint
from daemon.control.thesis_planner import ThesisPlanner
from daemon.flight.autoland import LandingFlight
from daemon.flight.intake import EstimateIntake
from daemon.flight.log import CoreTransition, TransitionLog
from daemon.flight.oneshots import OneShots
from daemon.flight.operator import OperatorModes
from daemon.flight.safety import SafetyMonitor
from daemon.interface import CommandRejected, Mode
from daemon.settings import Settings
from drivers.ardrone2.navdata import Navdata
from estimation.fused import EstimateSource, FusedEstimate
from estimation.vision_types import PoseEstimate, VisionResult

PlannerName = Literal["autonomous", "thesis"]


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
    """Deterministic flight logic; see the module docstring for the contract.

    It owns the mode, the set-point and the one-shot commands, and each tick
    hands the flying to one part (:mod:`daemon.flight`): the safety rules
    first, then the operator's modes or the landing planner.
    """

    def __init__(self, settings: Settings, estimator: Literal["ekf", "baseline"] = "ekf") -> None:
        self.settings = settings
        self.estimator = estimator
        self._intake = EstimateIntake(settings)
        self.ekf = self._intake.ekf
        self.baseline = self._intake.baseline
        self._log = TransitionLog()
        self.transitions: list[CoreTransition] = self._log.entries
        self._safety = SafetyMonitor(settings.safety, self._log)
        self._operator = OperatorModes(settings.control, settings.safety)
        self._landing = LandingFlight(settings, self._log)
        self.controller = PositionController(settings.control)  # thesis Table 4.2: SETPOINT mode and the thesis planner
        self.mode: Mode = Mode.MANUAL
        self.setpoint: Setpoint | None = None
        self._shots = OneShots()
        self._last_tick: float | None = None
        self._last_actions = Actions()
        self._warnings: tuple[str, ...] = ()

    # ---- inputs ----------------------------------------------------------------

    def on_navdata(self, nav: Navdata, t: float) -> None:
        """Feed one parsed navdata packet received at ``t`` (see :meth:`EstimateIntake.on_navdata`)."""
        self._intake.on_navdata(nav, t)

    def on_vision(self, result: VisionResult, t: float) -> None:
        """Feed one vision result that arrived at ``t`` (see :meth:`EstimateIntake.on_vision`)."""
        if self._intake.on_vision(result, t):
            turn = self._intake.frame_turn()  # an EKF restart turned the pad frame: turn what is in it, not the drone
            if turn:
                self.controller.turn_frame(turn)
                self._landing.turn_frame(turn)

    def attitude_at(self, t: float) -> tuple[float, float] | None:
        """Navdata (roll, pitch) nearest to ``t`` — e.g. an image's capture time, for the vision's tilt compensation."""
        return self._intake.attitude_at(t)

    @property
    def navdata_ignored(self) -> int:
        return self._intake.navdata_ignored

    @property
    def vision_rejected(self) -> int:
        return self._intake.vision_rejected

    @property
    def planner(self) -> AutonomousLanding | ThesisPlanner | None:
        return self._landing.planner

    # ---- operator commands -------------------------------------------------------

    def takeoff(self, t: float | None = None) -> None:
        if self.mode is Mode.EMERGENCY:
            self._set_mode(t, Mode.MANUAL, "take-off after emergency")
        self._safety.check_takeoff(self._intake.battery)
        if self.mode is Mode.AUTOLAND:
            self._set_mode(t, Mode.MANUAL, "take-off ends the landing")  # a finished planner would land again
        self._shots.request_takeoff("operator take-off")

    def land(self, t: float | None = None) -> None:
        if self.mode is Mode.AUTOLAND:
            self.abort_landing(t, "operator land command")
        self._shots.request_land("operator land")

    def start_landing(self, planner: PlannerName = "autonomous", t: float | None = None) -> None:
        if self.mode is Mode.EMERGENCY:
            raise CommandRejected("in EMERGENCY: take off again first")
        self._landing.start(planner)
        self._shots.land_sent = False
        self._intake.restart_search()  # a new search starts from here
        self.controller.reset()
        self._set_mode(t, Mode.AUTOLAND, f"{planner} landing started")

    def abort_landing(self, t: float | None = None, reason: str = "operator abort") -> None:
        if self.mode is not Mode.AUTOLAND or self.planner is None:
            raise CommandRejected("no landing in progress")
        self._landing.abort(self._now(t), reason)
        self._set_mode(t, Mode.SETPOINT, reason)
        self.setpoint = self._hold_here()

    def emergency(self, t: float | None = None) -> Actions:
        """Cut the motors: returns the actions to send *now*; every later tick sends nothing else."""
        self._set_mode(t, Mode.EMERGENCY, "emergency stop")
        self._shots.cancel()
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
        self._operator.set_sticks(x, y, z, yaw, t)

    def external_velocity(self, vx: float, vy: float, vz: float, yaw_rate: float, hold_s: float, t: float) -> None:
        """An external controller's pad-frame velocity wish (m/s, rad/s), valid for ``hold_s``."""
        if self.mode is Mode.EMERGENCY:
            raise CommandRejected("in EMERGENCY: external commands refused")
        self._operator.set_external(vx, vy, vz, yaw_rate, hold_s, t)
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
        reasons: list[str] = []
        if self.mode is Mode.EMERGENCY:
            return Actions(reasons=("emergency",))
        shots = self._shots
        shots.begin_tick(reasons)
        warnings: list[str] = []
        estimate = self.control_estimate(t)

        # Safety rules by timestamps, before any mode logic.
        override = self._safety.check(t, self._intake.navdata_age(t), self._intake.battery, self.flying)
        if override is not None:
            self._warnings = (override.text,)
            if override.lands:
                if self.mode is Mode.AUTOLAND:
                    self._landing.abort_unless_committed(t, override.text)
                return Actions(land=shots.land_once() or shots.land, takeoff=False, hover=False, reasons=(*reasons, override.text))
            return Actions(hover=True, takeoff=shots.takeoff, land=shots.land, reasons=(*reasons, override.text))

        move: Move | None
        if self.mode is Mode.MANUAL:
            move, why = self._operator.manual(t, self._intake.vision_age(t), warnings)
        elif self.mode is Mode.SETPOINT:
            if self.setpoint is None:
                self.setpoint = self._hold_here()
            # Still None (nothing to hold at) with live sticks, this fails the tick: a hover with the error as reason.
            self.setpoint = self._operator.steered(t, self.setpoint, self._last_tick)  # type: ignore[arg-type]
            move, why = self._operator.fly_setpoint(t, estimate, self.setpoint, self.controller)
        elif self.mode is Mode.EXTERNAL:
            move, why = self._operator.external(t, estimate, warnings)
        else:
            plan = self._landing.plan(t, estimate, self._intake)
            if plan.setpoint is not None:
                self.setpoint = plan.setpoint
            move, why, land = self._landing.fly(t, plan, self.controller)
            if land and shots.land_once():
                shots.land = True
        if why:
            reasons.append(why)
        self._warnings = tuple(warnings)
        if (not self.flying or shots.land_sent) and not shots.takeoff:
            move = None  # on the deck, or landing: PCMD would do nothing useful; keep the link alive with hover
        return Actions(takeoff=shots.takeoff, land=shots.land, move=move, hover=move is None, reasons=tuple(reasons))

    # ---- snapshot & helpers ---------------------------------------------------------

    @property
    def flying(self) -> bool:
        return self._intake.flying

    @property
    def phase(self) -> str:
        return self._landing.phase(self.mode is Mode.AUTOLAND)

    def snapshot(self, t: float) -> CoreSnapshot:
        return CoreSnapshot(
            t=t,
            mode=self.mode,
            planner=None if self.planner is None else self.planner.name,
            phase=self.phase,
            flying=self.flying,
            fused=self.ekf.estimate(t),
            baseline=self.baseline.estimate(t),
            vision=dict(self._intake.vision),
            setpoint=self.setpoint,
            transitions=tuple(self.transitions[-200:]),
            warnings=self._warnings,
            battery_percent=self._intake.battery,
            navdata_age_s=self._intake.navdata_age(t),
            vision_age_s=self._intake.vision_age(t),
            last_actions=self._last_actions,
        )

    def _hold_here(self) -> Setpoint | None:
        estimate = self.control_estimate(self._now(None))
        if estimate is None:
            return None
        return Setpoint(clamp_setpoint(estimate.position, self.settings.control), estimate.yaw)

    def _now(self, t: float | None) -> float:
        if t is not None:
            return t
        return self._last_tick if self._last_tick is not None else (self._intake.nav_t or 0.0)

    def _set_mode(self, t: float | None, mode: Mode, reason: str) -> None:
        if mode is self.mode:
            return
        self._log.add(self._now(t), "mode", self.mode.value, mode.value, reason)
        self.mode = mode
        self.controller.reset()
        self._landing.landing_controller.reset()


__all__ = ["Actions", "CoreSnapshot", "CoreTransition", "FlightCore", "Mode", "EstimateSource"]
