"""The daemon's internal values as the console's typed views (:mod:`daemon.interface`): degrees at this edge, σ beside every estimate."""

from __future__ import annotations

import math

import numpy as np

from daemon.components.recording import ctrl_name
from daemon.interface import NavdataView, PoseView
from drivers.ardrone2.navdata import DroneState, Navdata
from estimation.fused import FusedEstimate
from estimation.vision_types import PoseEstimate

_FUSED_INDICES = [0, 1, 2, 6]  # (x, y, z, yaw) rows of the 7×7 (x, y, z, vx, vy, vz, yaw) covariance


def navdata_view(nav: Navdata) -> NavdataView:
    f = nav.flu
    return NavdataView(
        t=nav.received_at,
        sequence=nav.sequence,
        ctrl_state=ctrl_name(nav.ctrl_state),
        flying=DroneState.FLYING in nav.state,
        emergency=DroneState.EMERGENCY in nav.state,
        battery_percent=float(nav.battery_percent or 0.0),
        battery_low=DroneState.BATTERY_LOW in nav.state,
        roll_deg=math.degrees(f.roll) if f else 0.0,
        pitch_deg=math.degrees(f.pitch) if f else 0.0,
        yaw_deg=math.degrees(f.yaw) if f else 0.0,
        altitude_m=f.altitude if f else 0.0,
        velocity=[f.vx, f.vy, f.vz] if f else [0.0, 0.0, 0.0],
    )


def _std_view(cov: np.ndarray) -> list[float]:
    diag = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return [float(diag[0]), float(diag[1]), float(diag[2]), math.degrees(float(diag[3]))]


def fused_view(estimate: FusedEstimate | None, source: str, now: float) -> PoseView | None:
    if estimate is None:
        return None
    cov = np.asarray(estimate.covariance, dtype=float)[np.ix_(_FUSED_INDICES, _FUSED_INDICES)]
    return PoseView(
        t=estimate.t,
        x=float(estimate.position[0]),
        y=float(estimate.position[1]),
        z=float(estimate.position[2]),
        yaw_deg=math.degrees(estimate.yaw),
        covariance=cov.tolist(),
        std=_std_view(cov),
        source=f"{source}:{estimate.source.value}",
        age_s=max(0.0, now - estimate.t),
    )


def pose_view(estimate: PoseEstimate, source: str, now: float) -> PoseView:
    cov = np.asarray(estimate.covariance, dtype=float)
    finite = bool(np.all(np.isfinite(cov)))
    return PoseView(
        t=estimate.timestamp,
        x=estimate.x,
        y=estimate.y,
        z=estimate.z,
        yaw_deg=None if estimate.yaw is None else math.degrees(estimate.yaw),
        covariance=cov.tolist() if finite else None,
        std=_std_view(cov) if finite else None,
        source=source,
        age_s=max(0.0, now - estimate.timestamp),
    )


def truth_view(truth: dict, now: float) -> PoseView | None:
    """The simulator's ground-truth line (``body_position_l``, ``body_rpy_l``) as a pose; None if malformed."""
    try:
        x, y, z = (float(v) for v in truth["body_position_l"][:3])
        yaw_deg = math.degrees(float(truth["body_rpy_l"][2]))
    except (KeyError, TypeError, ValueError, IndexError):
        return None
    t = float(truth.get("received_t", now))
    return PoseView(t=t, x=x, y=y, z=z, yaw_deg=yaw_deg, source="truth", age_s=max(0.0, now - t))
