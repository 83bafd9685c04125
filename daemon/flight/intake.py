"""Navdata and vision into the estimators, and the drone's latest reported state.

Every input the flight core gets from the drone passes here: navdata feeds
the EKF, the thesis baseline and the search's dead reckoning; vision fixes
feed the EKF and the baseline at their capture time. What the drone reports
about itself (control state, battery, the link's last packet) is kept for the
safety rules and the planners to read.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from daemon.settings import Settings
from drivers.ardrone2.navdata import CtrlState, DroneState, Navdata
from estimation.baseline import BaselineEstimator
from estimation.dead_reckoning import DeadReckoning
from estimation.ekf import PadEkf
from estimation.frames import rot_z, wrap_angle
from estimation.fused import AmbiguousFix, EstimateSource, FusedEstimate, InertialSample, VisionFix, VisionObservation
from estimation.vision_types import PoseEstimate, VisionResult

_AIRBORNE = {CtrlState.FLYING, CtrlState.HOVERING, CtrlState.TAKEOFF, CtrlState.GOTOFIX, CtrlState.LANDING}


class EstimateIntake:
    """Feeds the estimators and remembers what the drone last said; never raises on a bad packet or fix (it counts them)."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.ekf = PadEkf(settings.ekf, settings.deck)
        self.baseline = BaselineEstimator(settings.filter)
        # Dead reckoning in a local frame anchored where a search began, for searching before the pad was ever seen.
        self._search_dr = DeadReckoning(settings.filter.dead_reckoning)
        self.nav: InertialSample | None = None
        self.nav_t: float | None = None  # when the last navdata packet (of any kind) arrived
        self.ctrl_state: CtrlState | int | None = None
        self.drone_state = DroneState(0)
        self.battery: float | None = None
        self.vision: dict[str, PoseEstimate] = {}
        self.vision_capture_t: float | None = None  # capture time of the newest fix the EKF took
        self.navdata_ignored = 0
        self.vision_rejected = 0
        self._attitudes: deque[tuple[float, float, float]] = deque(maxlen=64)
        self._frame_turn = 0.0  # the EKF's frame_turn already reported by frame_turn()

    def on_navdata(self, nav: Navdata, t: float) -> None:
        """Feed one parsed navdata packet received at ``t``; packets without the demo option only refresh the link."""
        self.nav_t = t
        self.drone_state = nav.state
        if nav.battery_percent is not None:
            self.battery = float(nav.battery_percent)
        if nav.ctrl_state is not None:
            self.ctrl_state = nav.ctrl_state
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
        self.nav = sample
        self._attitudes.append((t, f.roll, f.pitch))
        self.ekf.on_navdata(sample)
        self.baseline.on_navdata(sample, standstill=self.landed)
        self._search_dr.update(sample)

    def on_vision(self, result: VisionResult, t: float) -> bool:
        """Feed one vision result that arrived at ``t``; whether it held a fix for the estimators.

        ``result.estimate.timestamp`` is the frame's reception time; the
        configured video latency is subtracted to get the capture time the
        EKF applies the fix at.
        """
        self.vision = {name: est for name, est in result.per_method.items() if est is not None}
        estimate = result.estimate
        if estimate is None:
            return False
        capture_t = float(estimate.timestamp) - self.settings.ekf.video_latency_s
        try:
            fix = estimate.observation(capture_t)
        except ValueError:
            self.vision_rejected += 1
            return False
        if self.ekf.on_vision(fix):
            self.vision_capture_t = capture_t if self.vision_capture_t is None else max(self.vision_capture_t, capture_t)
        baseline_fix = self._baseline_fix(fix)
        if baseline_fix is not None:
            self.baseline.on_vision(baseline_fix)
        return True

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

    def frame_turn(self) -> float:
        """How far the EKF turned its pad frame (restarting on vision) since the last call; 0 when it did not."""
        turn = wrap_angle(self.ekf.frame_turn - self._frame_turn)
        if turn:
            self._frame_turn = self.ekf.frame_turn
        return turn

    def attitude_at(self, t: float) -> tuple[float, float] | None:
        """Navdata (roll, pitch) nearest to ``t`` — e.g. an image's capture time, for the vision's tilt compensation."""
        if not self._attitudes:
            return None
        _, roll, pitch = min(self._attitudes, key=lambda sample: abs(sample[0] - t))
        return roll, pitch

    @property
    def flying(self) -> bool:
        """In the air by the drone's control state (by its state word's flying bit before any control state came)."""
        if self.ctrl_state is None:
            return bool(self.drone_state & DroneState(1)) if self.drone_state else False
        try:
            return CtrlState(self.ctrl_state) in _AIRBORNE
        except ValueError:
            return False

    @property
    def landed(self) -> bool:
        """The drone's own control state says it is down."""
        return self.ctrl_state == CtrlState.LANDED

    def navdata_age(self, t: float) -> float | None:
        return None if self.nav_t is None else t - self.nav_t

    def vision_age(self, t: float) -> float | None:
        return None if self.vision_capture_t is None else t - self.vision_capture_t

    def restart_search(self) -> None:
        """A new search's local frame starts where the drone is now."""
        self._search_dr = DeadReckoning(self.settings.filter.dead_reckoning)

    def search_estimate(self, t: float) -> FusedEstimate | None:
        """Dead reckoning from where the search began (x along the nose then), until the pad is first seen."""
        if self.nav is None:
            return None
        if not self._search_dr.initialised:
            self._search_dr.fix(self.nav.t, np.array([0.0, 0.0, self.nav.altitude or 0.0]), 0.0)
        state = self._search_dr.state()
        if state is None:
            return None
        velocity = rot_z(state.yaw) @ self._search_dr.corrected_velocity(self.nav.velocity)
        position = state.position.copy()
        if self.nav.altitude is not None:
            position[2] = self.nav.altitude  # the ultrasound is a direct height over the surface
        drift = (self.settings.filter.drift_std_per_s * state.since_fix_s) ** 2
        covariance = np.diag([drift, drift, 0.05**2, 0.1**2, 0.1**2, 0.1**2, 0.1**2])
        return FusedEstimate(t, position, velocity, state.yaw, covariance, EstimateSource.DEAD_RECKONING, math.inf)
