"""Extended Kalman filter fusing vision fixes with navdata (thesis §6.1 future work).

State (15): drone position ``px, py`` in the pad frame, drone altitude ``zd``
above the deck's *mean* level, velocities ``vx, vy, vzd``, yaw ``psi`` in the
pad frame, deck heave ``h`` and its rate ``hv`` (a lightly damped oscillator
whose squared angular frequency ``w2`` is learnt too, so the filter can predict
when the deck is about to stop rising whatever the sea's period), and a
pad-frame bias ``bx, by`` of the optical-flow velocity (the sensor's own), and the
ship's motion over the water: the pad's horizontal velocity ``sx, sy`` through
the water (in the pad frame) and the pad frame's rate of turn ``r``.

The optical flow measures velocity relative to whatever surface is below: over
the deck that is the motion relative to the pad, over the water it adds the
ship's own velocity (``s + r × p``). Which surface is below is decided from the
position estimate and the deck's rectangle (``[deck]``); near an edge the
measurement is the moment-matched mixture of both. So the ship's velocity is
learnt while the drone sees the pad from over the water, and when the pad is
lost the estimate keeps sailing with the ship instead of stopping over the sea.
The IMU's yaw increments are in the world; the pad frame turns at ``r``.

The body's height above the pad is ``zd - h``: vision and the ultrasound both
measure that, while navdata's vertical speed measures ``vzd`` (or ``vzd - hv``
when it is taken relative to the surface, see ``navdata_vz_relative``), which
is what separates drone motion from deck motion.

Vision arrives ~100 ms after the image was captured. The filter keeps a short
history of states and navdata; a late fix is applied at its capture time and
the navdata since then is replayed, so latency does not turn into lag.
When vision drops out the filter keeps integrating navdata (dead reckoning)
and its covariance grows with the process noise — honestly, not by decree.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from estimation.compare_text import compared
from estimation.deck import DeckGeometry
from estimation.frames import wrap_angle
from estimation.fused import AmbiguousFix, EstimateSource, FusedEstimate, InertialSample, RelativeFix, VisionFix, VisionObservation

N_STATE = 15
PX, PY, ZD, VX, VY, VZD, PSI, H, HV, BX, BY, SX, SY, TURN, W2 = range(N_STATE)


class EkfSettings(BaseModel):
    """``[ekf]``: noise densities, gates and the latency history of the EKF."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    accel_noise: float = Field(gt=0, description="m/s² white horizontal acceleration density of the drone")
    accel_noise_z: float = Field(gt=0, description="m/s² white vertical acceleration density of the drone")
    yaw_noise: float = Field(gt=0, description="rad/√s random walk of yaw beyond the IMU's increments")
    heave_period_s: float = Field(gt=0, description="prior of the deck heave's period (learnt in flight)")
    heave_period_std_s: float = Field(gt=0, description="s, prior std of the heave period")
    heave_period_drift: float = Field(gt=0, description="s/√s random walk of the heave period (the sea changing)")
    heave_period_range_s: tuple[float, float] = Field(description="s, (shortest, longest) heave period the estimate is kept within")
    heave_damping: float = Field(ge=0, description="damping ratio of the heave oscillator model")
    heave_noise: float = Field(gt=0, description="m/s² white acceleration density driving the heave")
    bias_noise: float = Field(gt=0, description="m/s/√s random walk of the optical-flow velocity bias")
    velocity_std: float = Field(gt=0, description="m/s navdata velocity measurement noise")
    altitude_std: float = Field(gt=0, description="m ultrasound altitude noise")
    altitude_max: float = Field(gt=0, description="m; the ultrasound is not trusted above this")
    altitude_offset: float = Field(ge=0, description="m the body origin sits above the deck when the ultrasound reads 0 (standing)")
    altitude_over_pad_radius: float = Field(
        gt=0, description="m; the ultrasound only sees the deck within this horizontal distance of the pad"
    )
    navdata_vz_relative: bool = Field(description="navdata vz is relative to the surface below (not to the sea)")
    vision_std_floor: tuple[float, float] = Field(
        description="(m, rad) lower bound on the vision fix's stated std, position and yaw"
    )
    vision_gate: float = Field(gt=0, description="Mahalanobis² gate for vision fixes (outliers beyond are dropped)")
    navdata_gate: float = Field(gt=0, description="Mahalanobis² gate for navdata velocity and altitude")
    reinit_after_rejects: int = Field(ge=1, description="consecutive rejected, mutually consistent fixes that restart the filter on vision")
    reinit_after_s: float = Field(gt=0, description="...and they must span at least this long (a false detection seldom persists)")
    init_fixes: int = Field(ge=1, description="consecutive consistent fixes needed to start (or restart) the filter")
    init_window_s: float = Field(
        gt=0, description="s within which those fixes must fall (long enough for init_fixes when vision is starved to ~1 fps)"
    )
    reinit_spread: float = Field(gt=0, description="m; rejected fixes count as consistent when within this of each other")
    vision_min_height: float = Field(
        ge=0, description="m; below this ultrasound height fixes are ignored (the camera sees only part of the pad; dead reckoning bridges the last decimetres)"
    )
    max_fix_std: float = Field(gt=0, description="m; fixes whose own stated std exceeds this carry no usable information and are dropped")
    max_fix_std_per_m: float = Field(ge=0, description="m of tolerated stated std per metre of the fix's height (high up and off-centre an honest fix is less sure)")
    altitude_check: float = Field(gt=0, description="m; a fix whose height disagrees with the ultrasound by more (plus 10 %) is dropped")
    vision_timeout_s: float = Field(gt=0, description="after this without a fix the source reads dead reckoning")
    video_latency_s: float = Field(
        ge=0, le=1.0, description="s from image capture to the frame's reception stamp (subtracted to get the capture time)"
    )
    history_s: float = Field(gt=0, description="how far back a late vision fix can be applied at its capture time")
    navdata_update_hz: float = Field(gt=0, description="navdata updates per second used (higher rates are decimated)")
    navdata_reanchor_after: int = Field(
        ge=1, description="consecutive gated-out navdata updates after which velocity and height are re-anchored on navdata (a fall or a crash outruns the model)"
    )
    initial_velocity_std: float = Field(gt=0)
    initial_heave_std: float = Field(gt=0)
    initial_bias_std: float = Field(gt=0)
    ship_velocity_noise: float = Field(gt=0, description="m/s/√s random walk of the pad's velocity through the water (the ship speeding up, turning)")
    ship_turn_noise: float = Field(gt=0, description="rad/s/√s random walk of the pad frame's rate of turn")
    initial_ship_velocity_std: float = Field(gt=0, description="m/s, prior std of each component of the ship's velocity through the water (its mean is 0)")
    initial_ship_turn_std: float = Field(gt=0, description="rad/s, prior std of the ship's rate of turn (its mean is 0)")
    ultrasound_deck_probability: float = Field(
        gt=0, lt=1, description="the ultrasound is fused as a height over the deck only when the drone is over the deck with at least this probability"
    )
    surface_evidence_odds: float = Field(
        ge=1, description="how much likelier an ultrasound reading that matches the deck (or one that does not) makes the deck (or the water) below"
    )


@dataclass(slots=True)
class _Snapshot:
    """Filter state right after processing the event at ``t``."""

    t: float
    kind: str  # "nav" or "vision"
    payload: InertialSample | VisionObservation
    x: np.ndarray
    p: np.ndarray
    imu_yaw: float | None


@dataclass(frozen=True, slots=True)
class EkfStats:
    vision_applied: int
    vision_rejected: int
    vision_too_old: int
    navdata_applied: int
    navdata_rejected: int
    reinitialised: int


class PadEkf:
    """The EKF; feed it ``on_navdata`` and ``on_vision``; read ``estimate(t)``."""

    def __init__(self, settings: EkfSettings, deck: DeckGeometry | None = None) -> None:
        """``deck`` None: a pad on solid ground, the surface below is always the pad's."""
        self._s = settings
        self._deck = deck
        self._x: np.ndarray | None = None
        self._p = np.zeros((N_STATE, N_STATE))
        self._t = 0.0
        self._imu_yaw: float | None = None
        self._last_nav_update = -math.inf
        self._last_vision_t = -math.inf
        self._history: list[_Snapshot] = []
        self._rejected: list[VisionFix] = []
        self._candidates: list[VisionFix] = []  # fixes seen before the filter started
        self._counts = dict(vision_applied=0, vision_rejected=0, vision_too_old=0, navdata_applied=0, navdata_rejected=0, reinitialised=0)
        self._altitude: tuple[float, float] | None = None  # (t, body height over the deck by ultrasound)
        self._latest_nav: InertialSample | None = None
        self._nav_rejects = 0  # consecutive gated-out navdata velocity/altitude updates
        self._half_turn_assumed = False  # started on an ambiguous fix: no frame has shown which way the pad points yet
        self._surface_odds = (-math.inf, 1.0)  # (t, the ultrasound's odds deck : water at the latest navdata)
        # How far the pad frame has turned, summed over the restarts on vision (each redoes the yaw): whoever keeps
        # pad-frame quantities across a restart (integrators, a yaw set-point) turns them by its change.
        self.frame_turn = 0.0
        lo, hi = settings.heave_period_range_s
        self._w2_range = ((2.0 * math.pi / hi) ** 2, (2.0 * math.pi / lo) ** 2)

    # ---- public API -------------------------------------------------------------

    @property
    def initialised(self) -> bool:
        return self._x is not None

    @property
    def stats(self) -> EkfStats:
        return EkfStats(**self._counts)

    def on_navdata(self, sample: InertialSample) -> None:
        """Predict to the sample's time (yaw advanced by the IMU's change) and fuse its velocity/altitude."""
        self._latest_nav = sample
        if self._x is None:
            self._imu_yaw = sample.yaw
            return
        if sample.t < self._t:
            return  # out-of-order navdata: older than what we already fused
        if sample.t - self._last_nav_update < 1.0 / self._s.navdata_update_hz:
            return  # decimated; the next used sample's yaw change still covers this interval
        self._process_nav(sample)
        self._last_nav_update = sample.t
        self._push("nav", sample)

    def plausible(self, fix: VisionObservation) -> str | None:
        """Why a fix cannot be right whatever the filter's state (None: plausible).

        A fix that says it is unsure by metres carries nothing; one whose
        height disagrees with the ultrasound is a false detection (at 0.3 m
        the camera sees deck markings, not the whole pad).
        """
        s = self._s
        for covariance in _covariances(fix):
            if not _positive_semidefinite(covariance):
                return "its covariance is not positive semi-definite (a variance below zero or a correlation beyond ±1)"
        if isinstance(fix, AmbiguousFix):
            fix = fix.hypotheses[0]  # the hypotheses share height and position uncertainty
        if isinstance(fix, RelativeFix):
            variances, height = np.diag(np.asarray(fix.covariance, dtype=float)), fix.height
        else:
            variances, height = np.diag(np.asarray(fix.covariance, dtype=float))[:3], float(fix.position[2])
        stds = np.sqrt(np.clip(variances, 0.0, None))
        max_std = s.max_fix_std + s.max_fix_std_per_m * max(height, 0.0)  # high up and off-centre an honest fix is less sure
        if float(np.max(stds)) > max_std:
            stated, limit = compared(float(np.max(stds)), max_std)
            return f"stated std {stated} m above {limit} m"
        if self._altitude is not None and abs(self._altitude[0] - fix.t) < 0.2:
            if self._altitude[1] < s.vision_min_height:
                return f"below the vision floor ({self._altitude[1]:.2f} m < {s.vision_min_height} m by ultrasound)"
            if abs(height - self._altitude[1]) > s.altitude_check + 0.1 * self._altitude[1]:
                return f"height {height:.2f} m disagrees with the ultrasound's {self._altitude[1]:.2f} m"
        return None

    def on_vision(self, fix: VisionObservation) -> bool:
        """Fuse a vision fix at its capture time; returns False when it was gated out, implausible or too old.

        A :class:`VisionFix` is the full pose; a :class:`RelativeFix` (no yaw seen) is turned into the pad
        frame by the filter's yaw; an :class:`AmbiguousFix` (yaw modulo 180°) keeps the hypothesis the
        filter's yaw supports. The filter starts only on full or ambiguous fixes: a relative one has no yaw.
        """
        if self.plausible(fix) is not None:
            self._counts["vision_rejected"] += 1
            return False
        if self._x is None:
            if isinstance(fix, RelativeFix):
                return False
            if isinstance(fix, AmbiguousFix):
                return self._start_on_ambiguous(fix)
            # Start only on a consistent cluster of fixes: one 180°-flipped or ghost solution must not seed the filter.
            self._candidates = [f for f in self._candidates if fix.t - f.t <= self._s.init_window_s] + [fix]
            group = self._candidates[-self._s.init_fixes :]
            # At a low vision rate the fixes are far apart in time: allow the motion navdata reports over their span.
            speed = 0.0 if self._latest_nav is None else float(np.hypot(*np.asarray(self._latest_nav.velocity, dtype=float)[:2]))
            spread = self._s.reinit_spread + 0.5 * speed * (group[-1].t - group[0].t) + 2.0 * max(_horizontal_std(f) for f in group)
            if not _cluster(group, self._s.init_fixes, spread):
                return False
            self._initialise(fix)
            self._half_turn_assumed = False
            self._candidates.clear()
            self._push("vision", fix)
            return True
        if fix.t >= self._t:
            accepted = self._process_vision(fix)
            self._push("vision", fix)
            return accepted
        times = [snap.t for snap in self._history]
        index = bisect.bisect_right(times, fix.t) - 1
        if index < 0:
            self._counts["vision_too_old"] += 1
            return False
        later = self._history[index + 1 :]
        del self._history[index + 1 :]
        self._restore(self._history[index])
        accepted = self._process_vision(fix)
        self._push("vision", fix)
        for snap in later:
            if snap.kind == "nav":
                self._process_nav(snap.payload)  # type: ignore[arg-type]
            else:
                self._process_vision(snap.payload)  # type: ignore[arg-type]
            self._push(snap.kind, snap.payload)
        return accepted

    def _start_on_ambiguous(self, fix: AmbiguousFix) -> bool:
        """Start on a cluster of ambiguous fixes, each taken with the half-turn nearest the one before.

        Which half-turn is right cannot be known yet; either is self-consistent (body position and yaw turn
        together, so the commands it leads to are the same), and the first frame that shows the arrow
        re-starts the filter on the full pose (see ``_process_full``).
        """
        previous = self._candidates[-1].yaw if self._candidates and self._candidates[-1].yaw is not None else fix.hypotheses[0].yaw
        chosen = min(fix.hypotheses, key=lambda h: abs(wrap_angle(float(h.yaw) - float(previous))))
        started = self.on_vision(chosen)
        if started:
            self._half_turn_assumed = True
        return started

    def estimate(self, t: float) -> FusedEstimate | None:
        """The estimate predicted to ``t`` (not stored: asking never changes the filter)."""
        if self._x is None:
            return None
        x, p = self._x.copy(), self._p.copy()
        if t > self._t:
            x, p = self._predicted(x, p, t - self._t, 0.0)
        j = np.zeros((7, N_STATE))
        j[0, PX] = j[1, PY] = 1.0
        j[2, ZD], j[2, H] = 1.0, -1.0
        j[3, VX] = j[4, VY] = 1.0
        j[5, VZD], j[5, HV] = 1.0, -1.0
        j[6, PSI] = 1.0
        position = np.array([x[PX], x[PY], x[ZD] - x[H]])
        velocity = np.array([x[VX], x[VY], x[VZD] - x[HV]])
        if math.hypot(x[PX], x[PY]) < self._s.altitude_over_pad_radius and position[2] < self._s.altitude_offset:
            position[2], velocity[2] = self._s.altitude_offset, max(float(velocity[2]), 0.0)  # the deck stops a prediction, as in _floor_on_deck
        age = t - self._last_vision_t
        source = EstimateSource.VISION if age <= self._s.vision_timeout_s else EstimateSource.DEAD_RECKONING
        return FusedEstimate(
            t=t,
            position=position,
            velocity=velocity,
            yaw=wrap_angle(float(x[PSI])),
            covariance=j @ p @ j.T,
            source=source,
            vision_age_s=age,
            deck_heave=float(x[H]),
            deck_heave_rate=float(x[HV]),
            deck_heave_std=float(math.sqrt(max(p[H, H], 0.0))),
            deck_heave_period_s=float(2.0 * math.pi / math.sqrt(x[W2])),
            ship_velocity=np.array([x[SX], x[SY]]),
            ship_velocity_covariance=p[SX : SY + 1, SX : SY + 1].copy(),
            ship_turn_rate=float(x[TURN]),
            over_deck=self._over_deck(x, p, t),
            extras={"bias_x": float(x[BX]), "bias_y": float(x[BY])},
        )

    # ---- internals ---------------------------------------------------------------

    def _initialise(self, fix: VisionFix) -> None:
        s = self._s
        x = np.zeros(N_STATE)
        x[PX], x[PY], x[ZD] = np.asarray(fix.position, dtype=float)
        x[PSI] = fix.yaw if fix.yaw is not None else 0.0
        r = self._vision_covariance(fix)
        p = np.zeros((N_STATE, N_STATE))
        p[:3, :3] = r[:3, :3]
        p[ZD, ZD] += s.initial_heave_std**2
        p[PSI, PSI] = r[3, 3] if fix.yaw is not None else math.pi**2
        for i in (VX, VY, VZD):
            p[i, i] = s.initial_velocity_std**2
        p[H, H] = s.initial_heave_std**2
        p[H, ZD] = p[ZD, H] = s.initial_heave_std**2  # zd - h is what vision measured
        x[W2] = (2.0 * math.pi / s.heave_period_s) ** 2
        p[HV, HV] = s.initial_heave_std**2 * x[W2]
        p[W2, W2] = _w2_std(s.heave_period_s, s.heave_period_std_s) ** 2
        p[BX, BX] = p[BY, BY] = s.initial_bias_std**2
        p[SX, SX] = p[SY, SY] = s.initial_ship_velocity_std**2
        p[TURN, TURN] = s.initial_ship_turn_std**2
        nav = self._latest_nav
        if nav is not None and abs(nav.t - fix.t) < 0.5:
            c, sn = math.cos(x[PSI]), math.sin(x[PSI])
            v = np.asarray(nav.velocity, dtype=float)
            x[VX], x[VY], x[VZD] = c * v[0] - sn * v[1], sn * v[0] + c * v[1], v[2]  # the ship's velocity is 0 a priori
            self._imu_yaw = nav.yaw
        if self._x is not None:
            # A restart on vision redoes the drone's pose; what was learnt of the ship and the sea stays
            # (the heave too: the fix's height is over the deck as it is now, not over its mean level).
            keep = [H, HV, SX, SY, TURN, W2]
            x[keep] = self._x[keep]
            p[np.ix_(keep, keep)] = self._p[np.ix_(keep, keep)]
            x[ZD] = float(fix.position[2]) + x[H]
            p[ZD, keep] = p[keep, ZD] = p[H, keep]  # zd = fix height + h
            p[ZD, ZD] = r[2, 2] + p[H, H]
            self.frame_turn = wrap_angle(self.frame_turn + float(x[PSI]) - float(self._x[PSI]))
            self._counts["reinitialised"] += 1
        self._x, self._p, self._t = x, p, fix.t
        self._last_vision_t = fix.t
        self._rejected.clear()
        self._history.clear()

    def _push(self, kind: str, payload: InertialSample | VisionFix) -> None:
        assert self._x is not None
        self._history.append(_Snapshot(self._t, kind, payload, self._x.copy(), self._p.copy(), self._imu_yaw))
        horizon = self._t - self._s.history_s
        drop = 0
        while drop < len(self._history) - 1 and self._history[drop].t < horizon:
            drop += 1
        if drop:
            del self._history[:drop]

    def _restore(self, snap: _Snapshot) -> None:
        self._x, self._p, self._t, self._imu_yaw = snap.x.copy(), snap.p.copy(), snap.t, snap.imu_yaw

    def _predicted(self, x: np.ndarray, p: np.ndarray, dt: float, delta_yaw: float) -> tuple[np.ndarray, np.ndarray]:
        s = self._s
        f = np.eye(N_STATE)
        f[PX, VX] = f[PY, VY] = f[ZD, VZD] = dt
        f[H, HV] = dt
        # Heave: ḣv = −w2·h − 2ζ√w2·ḣ, nonlinear in the learnt w2.
        w2 = float(x[W2])
        w = math.sqrt(w2)
        heave_accel = -w2 * x[H] - 2.0 * s.heave_damping * w * x[HV]
        f[HV, H] = -w2 * dt
        f[HV, HV] = 1.0 - 2.0 * s.heave_damping * w * dt
        f[HV, W2] = (-x[H] - s.heave_damping * x[HV] / w) * dt
        f[PSI, TURN] = -dt  # the IMU's yaw is the world's; the pad frame turns with the ship
        hv = x[HV] + heave_accel * dt
        x = f @ x
        x[HV] = hv
        x[W2] = min(max(x[W2], self._w2_range[0]), self._w2_range[1])
        x[PSI] = wrap_angle(float(x[PSI]) + delta_yaw)
        q = np.zeros((N_STATE, N_STATE))
        for pos, vel, density in ((PX, VX, s.accel_noise), (PY, VY, s.accel_noise), (ZD, VZD, s.accel_noise_z), (H, HV, s.heave_noise)):
            a = density**2
            q[pos, pos] = a * dt**3 / 3.0
            q[pos, vel] = q[vel, pos] = a * dt**2 / 2.0
            q[vel, vel] = a * dt
        q[PSI, PSI] = s.yaw_noise**2 * dt
        q[BX, BX] = q[BY, BY] = s.bias_noise**2 * dt
        q[SX, SX] = q[SY, SY] = s.ship_velocity_noise**2 * dt
        q[TURN, TURN] = s.ship_turn_noise**2 * dt
        q[W2, W2] = _w2_std(2.0 * math.pi / w, s.heave_period_drift) ** 2 * dt
        return x, f @ p @ f.T + q

    def _predict_to(self, t: float, delta_yaw: float) -> None:
        assert self._x is not None
        dt = t - self._t
        if dt > 0.0 or delta_yaw != 0.0:
            self._x, self._p = self._predicted(self._x, self._p, max(dt, 0.0), delta_yaw)
        self._t = max(self._t, t)

    def _innovation(self, z: np.ndarray, hx: np.ndarray, h: np.ndarray, r: np.ndarray, angle_rows: tuple[int, ...] = ()) -> tuple[np.ndarray, np.ndarray] | None:
        """The innovation (angles wrapped) and its inverse covariance; None when that is not invertible."""
        y = z - hx
        for row in angle_rows:
            y[row] = wrap_angle(float(y[row]))
        try:
            return y, np.linalg.inv(h @ self._p @ h.T + r)
        except np.linalg.LinAlgError:
            return None

    def _update(self, z: np.ndarray, hx: np.ndarray, h: np.ndarray, r: np.ndarray, gate: float, angle_rows: tuple[int, ...] = ()) -> bool:
        assert self._x is not None
        innovation = self._innovation(z, hx, h, r, angle_rows)
        if innovation is None:
            return False
        y, s_inv = innovation
        if float(y @ s_inv @ y) > gate:
            return False
        k = self._p @ h.T @ s_inv
        self._x = self._x + k @ y
        self._x[PSI] = wrap_angle(float(self._x[PSI]))
        # A linearised update may step the heave's w2 past zero (a heave fix far from its prediction); the model
        # holds only for a period in range, and a negative w2 has no period at all.
        self._x[W2] = min(max(float(self._x[W2]), self._w2_range[0]), self._w2_range[1])
        i_kh = np.eye(N_STATE) - k @ h
        self._p = i_kh @ self._p @ i_kh.T + k @ r @ k.T  # Joseph form: stays symmetric positive
        return True

    def _process_nav(self, sample: InertialSample) -> None:
        assert self._x is not None
        delta_yaw = 0.0 if self._imu_yaw is None else wrap_angle(sample.yaw - self._imu_yaw)
        self._imu_yaw = sample.yaw
        self._predict_to(sample.t, delta_yaw)
        s = self._s
        self._surface_odds = (sample.t, self._ultrasound_odds(sample))
        hx, h, r = self._flow_model(self._x, self._p)
        ok = self._update(np.asarray(sample.velocity, dtype=float), hx, h, r, s.navdata_gate)
        self._counts["navdata_applied" if ok else "navdata_rejected"] += 1
        x = self._x
        over_deck = math.hypot(x[PX], x[PY]) < s.altitude_over_pad_radius and self._over_deck(x, self._p) >= s.ultrasound_deck_probability
        alt_ok = True
        if sample.altitude is not None and 0.0 < sample.altitude < s.altitude_max and over_deck:
            self._altitude = (sample.t, float(sample.altitude))
            # Height of the sensor above the deck: body height minus tilt effects are small at ±12°.
            ha = np.zeros((1, N_STATE))
            ha[0, ZD], ha[0, H] = 1.0, -1.0
            alt_ok = self._update(np.array([sample.altitude]), np.array([self._x[ZD] - self._x[H]]), ha, np.array([[s.altitude_std**2]]), s.navdata_gate)
            if not alt_ok:
                self._counts["navdata_rejected"] += 1
        self._nav_rejects = 0 if ok and alt_ok else self._nav_rejects + 1
        if self._nav_rejects >= s.navdata_reanchor_after:
            self._reanchor(sample, over_deck)
        self._floor_on_deck()

    def _over_deck(self, x: np.ndarray, p: np.ndarray, t: float | None = None) -> float:
        """P(the drone is over the deck): from the position estimate and the deck's rectangle, weighed by what the
        ultrasound said at the latest navdata (unless that is older than ``t`` by a navdata period or more); 1
        without a deck (a pad on the ground)."""
        if self._deck is None:
            return 1.0
        prior = self._deck.over_probability(float(x[PX]), float(x[PY]), p[PX : PY + 1, PX : PY + 1])
        said_at, odds = self._surface_odds
        if t is not None and t - said_at > 1.0 / self._s.navdata_update_hz + 1e-9:
            return prior
        return prior * odds / (prior * odds + 1.0 - prior)

    def _ultrasound_odds(self, sample: InertialSample) -> float:
        """How much likelier the ultrasound's reading is over the deck than over the water (1: it cannot tell).

        Over the deck it reads the height over the deck the filter expects (within the plausibility check's
        tolerance, widened by a tenth of the distance from the pad for a rolling deck); over the water it reads
        the freeboard more, or nothing at all (deaf) where the deck would still be in range. That keeps a long
        dead reckoning over the deck, whose position std has grown to metres, from taking the flow for the
        water's and its unknown ship velocity for its own."""
        s = self._s
        assert self._x is not None
        expected = float(self._x[ZD] - self._x[H])
        if expected > s.altitude_max - s.altitude_check:
            return 1.0  # the deck itself would be out of the ultrasound's range
        if sample.altitude is None:
            return 1.0 / s.surface_evidence_odds
        tolerance = s.altitude_check + 0.1 * (expected + math.hypot(self._x[PX], self._x[PY]))
        if abs(sample.altitude - expected) <= tolerance:
            return s.surface_evidence_odds
        return 1.0 / s.surface_evidence_odds if sample.altitude > expected else 1.0

    def _water_velocity(self, x: np.ndarray) -> tuple[float, float]:
        """Velocity through the water of the point of the (extended) pad frame the drone is at: what the
        optical flow adds over the water — the ship's velocity s plus the turn's r × p (pad frame)."""
        return float(x[SX] - x[TURN] * x[PY]), float(x[SY] + x[TURN] * x[PX])

    def _flow_model(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predicted navdata velocity, its Jacobian and noise: body frame Rz(psi)ᵀ (v + b + w·(s + r × p)),
        w = P(over the water); vertical as measured (absolute, or relative to the surface when configured).

        Near the deck's edge the two hypotheses are moment-matched: the prediction is their weighted mean and
        the noise grows by w(1 − w)·g gᵀ, g the water's contribution (so a doubtful surface weighs little)."""
        s = self._s
        water = 1.0 - self._over_deck(x, p)
        gx, gy = self._water_velocity(x)
        c, sn = math.cos(x[PSI]), math.sin(x[PSI])
        ux, uy = x[VX] + x[BX] + water * gx, x[VY] + x[BY] + water * gy
        hx = np.array([c * ux + sn * uy, -sn * ux + c * uy, x[VZD] - (x[HV] if s.navdata_vz_relative else 0.0)])
        # ∂(ux, uy)/∂state for the states the horizontal flow depends on.
        du = {VX: (1.0, 0.0), VY: (0.0, 1.0), BX: (1.0, 0.0), BY: (0.0, 1.0), SX: (water, 0.0), SY: (0.0, water)}
        du[TURN] = (-water * x[PY], water * x[PX])
        du[PX] = (0.0, water * x[TURN])
        du[PY] = (-water * x[TURN], 0.0)
        h = np.zeros((3, N_STATE))
        for k, (dx, dy) in du.items():
            h[0, k] = c * dx + sn * dy
            h[1, k] = -sn * dx + c * dy
        h[0, PSI] = -sn * ux + c * uy
        h[1, PSI] = -c * ux - sn * uy
        h[2, VZD] = 1.0
        if s.navdata_vz_relative:
            h[2, HV] = -1.0
        r = np.eye(3) * s.velocity_std**2
        g_body = np.array([c * gx + sn * gy, -sn * gx + c * gy])
        r[:2, :2] += water * (1.0 - water) * np.outer(g_body, g_body)
        return hx, h, r

    def _reanchor(self, sample: InertialSample, over_deck: bool) -> None:
        """Navdata has disagreed with the model for a while (a fall after an emergency, a crash, a hand catch):
        the gates would lock it out for good, so take its velocity (and ultrasound height) as they are."""
        assert self._x is not None
        s = self._s
        c, sn = math.cos(self._x[PSI]), math.sin(self._x[PSI])
        v = np.asarray(sample.velocity, dtype=float)
        water = 1.0 - self._over_deck(self._x, self._p)
        gx, gy = self._water_velocity(self._x)
        self._x[VX] = c * v[0] - sn * v[1] - self._x[BX] - water * gx
        self._x[VY] = sn * v[0] + c * v[1] - self._x[BY] - water * gy
        self._x[VZD] = v[2] + (self._x[HV] if s.navdata_vz_relative else 0.0)
        rows = [VX, VY, VZD]
        if over_deck and sample.altitude is not None and 0.0 < sample.altitude < s.altitude_max:
            self._x[ZD] = float(sample.altitude) + self._x[H]
            rows.append(ZD)
        for i in rows:
            self._p[i, :] = 0.0
            self._p[:, i] = 0.0
        for i in (VX, VY, VZD):
            self._p[i, i] = s.velocity_std**2
        if ZD in rows:
            self._p[ZD, ZD] = s.altitude_std**2 + self._p[H, H]
            self._p[ZD, H] = self._p[H, ZD] = self._p[H, H]  # zd - h is what the ultrasound measured
        self._nav_rejects = 0
        self._counts["reinitialised"] += 1

    def _floor_on_deck(self) -> None:
        """Over the deck the body cannot be below it: the body origin stands ``altitude_offset`` above the deck at
        the lowest. A prediction through the deck (a fall, a hard touchdown) is stopped there, not reported
        as a drone under the pad with a confident σ."""
        assert self._x is not None
        x = self._x
        if math.hypot(x[PX], x[PY]) >= self._s.altitude_over_pad_radius:
            return
        floor = x[H] + self._s.altitude_offset
        if x[ZD] < floor:
            x[ZD] = floor
            if x[VZD] < x[HV]:
                x[VZD] = x[HV]  # resting on the deck: moving with it, not through it

    def _vision_covariance(self, fix: VisionFix) -> np.ndarray:
        r = np.asarray(fix.covariance, dtype=float).copy()
        r = 0.5 * (r + r.T)
        pos_floor, yaw_floor = self._s.vision_std_floor
        for i in range(3):
            r[i, i] = max(r[i, i], pos_floor**2)
        r[3, 3] = max(r[3, 3], yaw_floor**2)
        return r

    def _process_vision(self, fix: VisionObservation) -> bool:
        assert self._x is not None
        self._predict_to(fix.t, 0.0)
        if isinstance(fix, RelativeFix):
            return self._counted(self._process_relative(fix), fix.t)
        if isinstance(fix, AmbiguousFix):
            resolved = self._resolve_half_turn(fix)
            if resolved is None:
                self._counts["vision_rejected"] += 1
                return False
            fix = resolved
        return self._process_full(fix)

    def _process_full(self, fix: VisionFix) -> bool:
        """The full pose (or the position alone when the fix has no yaw): a direct measurement of the state."""
        assert self._x is not None
        if self._half_turn_assumed and fix.yaw is not None:
            if abs(wrap_angle(float(fix.yaw) - float(self._x[PSI]))) > math.pi / 2:
                self._initialise(fix)  # the first frame to show the arrow says the assumed half-turn was the other one
                self._half_turn_assumed = False
                self._counts["vision_applied"] += 1
                return True
            self._half_turn_assumed = False
        if fix.yaw is not None:
            # The half-turn nearer the filter, not the first that passes: a fix with a loose yaw σ can pass the gate
            # with its yaw half a turn off, and a linear update through a ±π yaw innovation throws the velocity off
            # by metres a second (through the yaw's cross-covariances) instead of turning the fix.
            fix = min((fix, _half_turned(fix)), key=self._vision_distance)
        ok = self._vision_update(fix)
        if ok:
            return self._counted(True, fix.t)
        self._counts["vision_rejected"] += 1
        self._rejected.append(fix)
        horizon = fix.t - 2.0 * self._s.reinit_after_s
        self._rejected = [f for f in self._rejected if f.t >= horizon]
        if self._consistent_rejects():
            self._initialise(fix)  # persistent, self-consistent fixes disagree with us: we are the outlier
            self._half_turn_assumed = False
            return True
        return False

    def _vision_update(self, fix: VisionFix) -> bool:
        """Fuse the fix's position (and yaw, when it has one) through the gate."""
        z, hx, h, r, angle_rows = self._vision_model(fix)
        return self._update(z, hx, h, r, self._s.vision_gate, angle_rows)

    def _vision_distance(self, fix: VisionFix) -> float:
        """The fix's Mahalanobis² distance from the filter's prediction (infinite when not invertible)."""
        innovation = self._innovation(*self._vision_model(fix))
        if innovation is None:
            return math.inf
        y, s_inv = innovation
        return float(y @ s_inv @ y)

    def _vision_model(self, fix: VisionFix) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
        """The full fix's measurement: (z, h(x), H, R, the rows that are angles)."""
        assert self._x is not None
        r = self._vision_covariance(fix)
        rows = 4 if fix.yaw is not None else 3
        h = np.zeros((rows, N_STATE))
        h[0, PX] = h[1, PY] = 1.0
        h[2, ZD], h[2, H] = 1.0, -1.0
        hx = np.array([self._x[PX], self._x[PY], self._x[ZD] - self._x[H]])
        z = np.asarray(fix.position, dtype=float).reshape(3)
        if fix.yaw is not None:
            h[3, PSI] = 1.0
            hx = np.append(hx, self._x[PSI])
            z = np.append(z, fix.yaw)
        return z, hx, h, r[:rows, :rows], (3,) if rows == 4 else ()

    def _process_relative(self, fix: RelativeFix) -> bool:
        """The pad relative to the body in the level body frame: ``Rz(psi)ᵀ · (0 − p)``, height ``−(zd − h)``.

        The filter's own yaw turns it into the pad frame (and the fix tells the yaw a little, through the
        Jacobian, when the drone is off the pad's centre).
        """
        assert self._x is not None
        x = self._x
        c, sn = math.cos(x[PSI]), math.sin(x[PSI])
        px, py = float(x[PX]), float(x[PY])
        hx = np.array([-(c * px + sn * py), sn * px - c * py, -(x[ZD] - x[H])])
        h = np.zeros((3, N_STATE))
        h[0, PX], h[0, PY], h[0, PSI] = -c, -sn, sn * px - c * py
        h[1, PX], h[1, PY], h[1, PSI] = sn, -c, c * px + sn * py
        h[2, ZD], h[2, H] = -1.0, 1.0
        r = np.asarray(fix.covariance, dtype=float).copy()
        r = 0.5 * (r + r.T)
        pos_floor = self._s.vision_std_floor[0]
        for i in range(3):
            r[i, i] = max(r[i, i], pos_floor**2)
        return self._update(np.asarray(fix.relative_body, dtype=float).reshape(3), hx, h, r, self._s.vision_gate)

    def _resolve_half_turn(self, fix: AmbiguousFix) -> VisionFix | None:
        """The hypothesis the filter's yaw supports, when its yaw tells them apart; else None.

        Each hypothesis' yaw innovation is weighed by the filter's and the fix's yaw variance: exactly one
        may pass the vision gate (both passing means the filter cannot tell a half-turn apart yet).
        """
        assert self._x is not None
        psi_var = float(self._p[PSI, PSI])
        passing = []
        for hyp in fix.hypotheses:
            yaw_var = self._vision_covariance(hyp)[3, 3] + psi_var
            d2 = wrap_angle(float(hyp.yaw) - float(self._x[PSI])) ** 2 / yaw_var
            if d2 <= self._s.vision_gate:
                passing.append(hyp)
        return passing[0] if len(passing) == 1 else None

    def _counted(self, ok: bool, t: float) -> bool:
        if ok:
            self._counts["vision_applied"] += 1
            self._rejected.clear()
            self._last_vision_t = max(self._last_vision_t, t)
        else:
            self._counts["vision_rejected"] += 1
        return ok

    def _consistent_rejects(self) -> bool:
        """Rejections persisted ``reinit_after_s`` without an accepted fix, and the latest ones agree with each other."""
        s = self._s
        if len(self._rejected) < s.reinit_after_rejects or self._rejected[-1].t - self._rejected[0].t < s.reinit_after_s:
            return False
        return _cluster(self._rejected[-s.init_fixes :], s.init_fixes, s.reinit_spread)


def _half_turned(fix: VisionFix) -> VisionFix:
    """The same fix with its yaw half a turn round: the H on the pad is symmetric, and where vision cannot see the
    arrow it may pick the wrong half turn. Seen in a frame turned by π the body is at (−x, −y, z), so the signs of
    the covariance between x or y and z or yaw change. The filter, which integrates the IMU's yaw, judges the half
    turn better; and a frame turned by π, used consistently, flies the drone exactly the same (the pad's centre is
    the same point), so flipping in flight — not staying flipped — is what must not happen."""
    assert fix.yaw is not None
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    position = np.asarray(fix.position, dtype=float) * np.array([-1.0, -1.0, 1.0])
    return VisionFix(fix.t, position, wrap_angle(fix.yaw + math.pi), flip @ np.asarray(fix.covariance, dtype=float) @ flip)


def _w2_std(period_s: float, period_std_s: float) -> float:
    """The std of w2 = (2π/T)² for a std of T (first order: |dw2/dT| = 2(2π)²/T³)."""
    return 2.0 * (2.0 * math.pi) ** 2 / period_s**3 * period_std_s


def _covariances(fix: VisionObservation) -> list[np.ndarray]:
    """Every covariance a fix states."""
    if isinstance(fix, AmbiguousFix):
        return [np.asarray(h.covariance, dtype=float) for h in fix.hypotheses]
    return [np.asarray(fix.covariance, dtype=float)]


def _positive_semidefinite(covariance: np.ndarray) -> bool:
    """Finite, and no eigenvalue below zero beyond rounding (relative to the largest)."""
    if not np.isfinite(covariance).all():
        return False
    eigenvalues = np.linalg.eigvalsh(0.5 * (covariance + covariance.T))
    return bool(eigenvalues[0] >= -1e-9 * max(float(eigenvalues[-1]), 1e-12))


def _horizontal_std(fix: VisionFix) -> float:
    """The larger horizontal std a fix states (m)."""
    return math.sqrt(max(float(fix.covariance[0, 0]), float(fix.covariance[1, 1]), 0.0))


def _cluster(fixes: list[VisionFix], needed: int, spread: float) -> bool:
    """``needed`` fixes whose positions lie within ``spread`` of their mean and whose yaws (if any) agree."""
    if len(fixes) < needed:
        return False
    positions = np.stack([np.asarray(f.position, dtype=float) for f in fixes])
    if float(np.max(np.linalg.norm(positions - positions.mean(axis=0), axis=1))) > spread:
        return False
    yaws = [f.yaw for f in fixes if f.yaw is not None]
    return all(abs(wrap_angle(y - yaws[-1])) <= 0.3 for y in yaws)
