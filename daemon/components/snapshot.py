"""The state at one instant, assembled from every component: what ``GET /api/state`` and the telemetry carry."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from daemon.components.events import EventLog
from daemon.components.gamepad_input import GamepadInput, gamepad_status
from daemon.components.link import LinkTarget
from daemon.components.navdata import NavdataStream
from daemon.components.rates import RateMeter
from daemon.components.recording import Recording
from daemon.components.truth import TruthOverlay
from daemon.components.views import fused_view, navdata_view, pose_view, truth_view
from daemon.components.vision import VisionResults
from daemon.core import FlightCore
from daemon.interface import LinkStatus, Rates, SetPoint, StateSnapshot
from daemon.preflight.runner import PreflightRunner
from drivers.ardrone2.drone import Drone


class StateAssembler:
    """``snapshot()`` reads every part once; it never waits and changes nothing."""

    def __init__(
        self,
        *,
        transitions_kept: int,
        target: LinkTarget,
        drone: Drone,
        core: FlightCore,
        events: EventLog,
        navdata: NavdataStream,
        vision: VisionResults,
        recording: Recording,
        gamepad: GamepadInput | None,
        truth: TruthOverlay | None,
        preflight: PreflightRunner,
        rates: dict[str, RateMeter],
        now: Callable[[], float],
    ) -> None:
        self._kept = transitions_kept
        self._target = target
        self._drone = drone
        self._core = core
        self._events = events
        self._navdata = navdata
        self._vision = vision
        self._recording = recording
        self._gamepad = gamepad
        self._truth = truth
        self._preflight = preflight
        self._rates = rates
        self._now = now

    def snapshot(self) -> StateSnapshot:
        t = self._now()
        core = self._core.snapshot(t)
        nav = self._navdata.latest
        navdata = navdata_view(nav) if nav is not None else None
        warnings = list(core.warnings)
        if self._vision.down:
            warnings.append("vision worker down: dead reckoning")
        sp = core.setpoint
        truth = self._truth.latest if self._truth is not None else None
        rate = {name: meter.rate(t) for name, meter in self._rates.items()}
        return StateSnapshot(
            t=t,
            wall_time=time.time(),
            mode=core.mode,
            phase=core.phase,
            transitions=self._events.recent(core.transitions, self._kept),
            flying=core.flying,
            link=LinkStatus(
                connected=self._drone.link_up,
                target=self._target.host,
                simulated=self._target.simulated,
                navdata_age_s=core.navdata_age_s,
                navdata_hz=rate["navdata"],
                video_fps=rate["video"],
                packets_rejected=sum(self._drone.stats.navdata_dropped.values()),
            ),
            navdata=navdata,
            battery_percent=core.battery_percent,
            attitude_deg=[navdata.roll_deg, navdata.pitch_deg, navdata.yaw_deg] if navdata is not None else None,
            altitude_m=navdata.altitude_m if navdata is not None else None,
            setpoint=SetPoint(x=sp.position[0], y=sp.position[1], z=sp.position[2], yaw_deg=math.degrees(sp.yaw)) if sp is not None else None,
            fused=fused_view(core.fused, "ekf", t),
            baseline=fused_view(core.baseline, "median_mean", t),
            vision={name: pose_view(est, name, t) for name, est in core.vision.items()},
            truth=truth_view(truth, t) if truth is not None else None,
            gamepad=gamepad_status(self._gamepad),
            recording=self._recording.status(),
            vision_worker=self._vision.status(t),
            rates=Rates(
                control_hz=rate["control"],
                telemetry_hz=rate["telemetry"],
                estimate_hz=rate["control"],
                video_fps=rate["video"],
                vision_fps=rate["vision"],
            ),
            warnings=warnings,
            preflight=self._preflight.verdict,
        )
