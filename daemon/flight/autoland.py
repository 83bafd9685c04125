"""Flying a landing planner: its guidance becomes a set-point, the set-point a move.

The autonomous landing flies the stiffer ``[control.autonomous]`` tuning,
with the nose and the tilt kept so that the pad stays in the bottom camera's
view, and the set-point's climb rate fed forward; the thesis planner flies
the thesis' controller (the flight core's) exactly as the thesis did.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from daemon.control.guidance import Guidance, GuidanceKind
from daemon.control.landing import AutonomousLanding, LandingInputs
from daemon.control.pid import Move, PositionController, Setpoint, clamp_setpoint
from daemon.control.thesis_planner import ThesisPlanner
from daemon.control.view import CameraView, ViewKeeper
from daemon.flight.intake import EstimateIntake
from daemon.flight.log import TransitionLog
from daemon.interface import CommandRejected
from daemon.settings import Settings
from estimation.fused import FusedEstimate


@dataclass(frozen=True, slots=True)
class LandingPlan:
    """The planner's decision on one tick, before it is flown."""

    guidance: Guidance
    estimate: FusedEstimate | None  # what it is flown on: the pad estimate, or the search's local dead reckoning
    setpoint: Setpoint | None  # the set-point to fly (clamped, the nose where the view keeper wants it), if any


class LandingFlight:
    """The running planner, the landing's controller and the view keeper; planner transitions go to the log."""

    def __init__(self, settings: Settings, log: TransitionLog) -> None:
        self.settings = settings
        self._log = log
        self.planner: AutonomousLanding | ThesisPlanner | None = None
        self.landing_controller = PositionController(settings.control.autonomous)
        self._view_frame = "pad"  # the frame the view keeper's steady tilt is in: "pad", or "search" (local)
        landing = settings.landing
        self.view_keeper = ViewKeeper(
            CameraView.of(settings.camera(settings.vision.camera)),
            settings.driver.drone_config.euler_angle_max,
            settings.pad.disc_radius,
            math.radians(landing.view_margin_deg),
            landing.view_tilt_time_s,
            math.radians(landing.view_yaw_min_tilt_deg),
            math.radians(landing.view_yaw_rate_deg_s),
        )

    def start(self, planner: str) -> None:
        """A fresh planner (raises :class:`CommandRejected` naming an unknown one), nothing kept from the last."""
        if planner == "autonomous":
            self.planner = AutonomousLanding(self.settings.landing)
        elif planner == "thesis":
            self.planner = ThesisPlanner(self.settings.planner)
        else:
            raise CommandRejected(f"unknown planner {planner!r}; use 'autonomous' or 'thesis'")
        self._log.new_planner()
        self.landing_controller.reset()
        self.view_keeper.reset()

    def turn_frame(self, turn: float) -> None:
        """The pad frame turned by ``turn`` (the EKF restarted): the controller's and the view keeper's pad-frame state with it."""
        self.landing_controller.turn_frame(turn)
        if self._view_frame == "pad":
            self.view_keeper.turn_frame(turn)

    @property
    def autonomous(self) -> bool:
        return isinstance(self.planner, AutonomousLanding)

    def abort(self, t: float, reason: str) -> None:
        """The operator abandons the landing."""
        assert self.planner is not None
        if isinstance(self.planner, AutonomousLanding):
            self.planner.abort(t, reason)
            self._log.copy_planner(self.planner.transitions)
        else:
            self._log.add(t, "planner", self.planner.state, "ABORT", reason)

    def abort_unless_committed(self, t: float, reason: str) -> None:
        """A safety rule lands the drone: the autonomous planner stops, unless already committed to its touchdown."""
        if isinstance(self.planner, AutonomousLanding) and not self.planner.committed:
            self.planner.abort(t, reason)
            self._log.copy_planner(self.planner.transitions)

    def phase(self, landing: bool) -> str:
        """The planner's phase while ``landing`` (AUTOLAND); after it, only an autonomous landing's end state."""
        if not landing or self.planner is None:
            if isinstance(self.planner, AutonomousLanding) and self.planner.phase is not None and self.planner.finished:
                return self.planner.phase.value
            return "IDLE"
        if isinstance(self.planner, AutonomousLanding):
            return self.planner.phase.value if self.planner.phase else "IDLE"
        return self.planner.state

    def plan(self, t: float, estimate: FusedEstimate | None, intake: EstimateIntake) -> LandingPlan:
        """Step the planner: with no pad estimate, the autonomous one searches on the local dead reckoning."""
        planner = self.planner
        assert planner is not None
        if isinstance(planner, AutonomousLanding):
            local = intake.search_estimate(t) if estimate is None else None
            inputs = LandingInputs(battery_percent=intake.battery, landed=intake.landed, altitude=intake.nav.altitude if intake.nav else None, local=local)
            guidance = planner.step(t, estimate, inputs)
            flown = local if guidance.local else estimate
        else:
            guidance = planner.step(t, estimate)
            flown = estimate
        self._log.copy_planner(planner.transitions)
        return LandingPlan(guidance, flown, self._setpoint(t, guidance, flown))

    def _setpoint(self, t: float, guidance: Guidance, flown: FusedEstimate | None) -> Setpoint | None:
        if guidance.kind is not GuidanceKind.SETPOINT:
            return None
        sp = guidance.setpoint
        assert sp is not None
        lowest = 0.0 if isinstance(self.planner, AutonomousLanding) and self.planner.committed else None  # down onto the deck
        setpoint = Setpoint(clamp_setpoint(np.array(sp.position), self.settings.control, lowest), sp.yaw, sp.velocity)
        if flown is None or not self.autonomous:
            return setpoint
        # Keep the pad in view: the nose across the steady tilt; searching, the body upwind of where the tilted camera
        # should look; the tilt bounded by the pad's place in the view (not known in the search's local frame).
        frame = "search" if guidance.local else "pad"
        if frame != self._view_frame:
            self.view_keeper.reset()  # its steady tilt and yaw are in the other frame
            self._view_frame = frame
        position = np.array(setpoint.position)
        if guidance.look:
            position[:2] += self.view_keeper.look_offset(float(flown.position[2]))
        return Setpoint(clamp_setpoint(position, self.settings.control, lowest), self.view_keeper.yaw(t, flown.yaw), setpoint.velocity)

    def fly(self, t: float, plan: LandingPlan, controller: PositionController) -> tuple[Move | None, str, bool]:
        """The move for ``plan`` (``controller`` flies the thesis planner), why, and whether to send land."""
        guidance = plan.guidance
        if guidance.kind is GuidanceKind.LAND:
            return None, "planner: land", True
        if guidance.kind is GuidanceKind.HOVER:
            return None, "planner: hover", False
        if guidance.kind is GuidanceKind.MOVE:
            return guidance.move, "planner: open-loop move", False
        estimate, setpoint = plan.estimate, plan.setpoint
        if estimate is None:
            return None, "planner: no estimate, hovering", False
        assert setpoint is not None
        if not self.autonomous:
            return controller.update(t, setpoint, estimate.position, estimate.velocity, estimate.yaw), "", False
        move = self.landing_controller.update(t, setpoint, estimate.position, estimate.velocity, estimate.yaw)
        if guidance.local or estimate.vision_age_s > self.settings.landing.view_keep_max_age_s:
            # Nothing in view to keep there: a lost pad is caught up with at full tilt (the ship outran a bounded one).
            self.view_keeper.record(t, move, estimate.yaw)
        else:
            move = self.view_keeper.limit(t, move, estimate.position, estimate.yaw)
        return self._with_climb_feedforward(move, setpoint, estimate), "", False

    def _with_climb_feedforward(self, move: Move, setpoint: Setpoint, estimate: FusedEstimate) -> Move:
        """Gaz is a vertical-speed set-point: add the one the set-point asks for in the world — its own rate over
        the deck plus the deck's heave rate — instead of waiting for the height error to grow. The autonomous
        planner's heights are over the deck's mean level, so in a swell this is its own climb or sink only and
        the drone holds still while the deck heaves below it; the touchdown is timed for a calm moment."""
        vz_max = self.settings.driver.drone_config.vz_max
        gaz = max(-1.0, min(1.0, move.gaz + (setpoint.velocity[2] + estimate.deck_heave_rate) / vz_max))
        return Move(move.roll, move.pitch, gaz, move.yaw)
