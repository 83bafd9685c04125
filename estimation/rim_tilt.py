"""The camera's tilt read off the rim's shape, fused with the navdata's.

Levelled with the true roll and pitch, the rim is an exact circle on the level plane (see ``estimation.pose``).
Levelled with a tilt that is off by δ, it is not: the error turns every ray, which shears the circle by about
``|w|·δ/2`` where the pad lies ``w`` off the image centre (at the centre a tilt moves it like a shift, to first
order). A circle fitted together with δ therefore measures the tilt: on clean renders of a sharp rim off the
centre to 0.03–0.07° at 1–2 m and 0.1–0.25° at 3–5 m, better than the navdata's 0.3°, whose error alone moves the
pad by 0.5 % of the height; at the centre only to 0.2–1.1° 2–5 m up.

A rim whose edge points are not on the pad's circle (blur drags them along its direction, a rope or a foot lies
on them, noise scatters a dusk frame's) bends the fit as readily, so a measurement is only offered when its fit
is tight and it agrees with the navdata within its σ (:func:`fuse_tilt`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimation.camera import CameraModel
from estimation.pose import to_level_plane
from estimation.vision_settings import RimTiltSettings

_STEP_RAD = 1e-4  # finite-difference step for the rays' change with the tilt


@dataclass(frozen=True)
class TiltMeasurement:
    """The tilt correction one rim shows on its own (the navdata not used)."""

    correction: np.ndarray  # δroll, δpitch (rad) to add to the tilt the rim was levelled with
    covariance: np.ndarray  # 2×2, rad²
    rms_px: float  # the fit's rms residual


@dataclass(frozen=True)
class TiltFix:
    """The tilt after fusing the rim's measurement with the navdata's: what every later step levels with."""

    roll: float
    pitch: float
    covariance: np.ndarray  # 2×2, rad²


def measure_tilt(
    edge_px: np.ndarray,
    camera: CameraModel,
    roll: float,
    pitch: float,
    circle: np.ndarray,
    pad_radius: float,
    point_sigma_px: float,
    settings: RimTiltSettings,
) -> TiltMeasurement | None:
    """Fit the rim's circle and the tilt error together, levelled at (roll, pitch) and started from ``circle``.

    Points off the fit beyond ``settings.outlier_mad`` of the residuals' spread (a rope's or a foot's edge on the
    rim) are dropped and the fit repeated, twice at most; None when more than ``settings.max_dropped`` of the
    points go, or the fit does not converge.
    """
    focal = 0.5 * (camera.fx + camera.fy)
    s, tx, ty = (float(v) for v in circle)
    x = np.array([tx, ty, s * pad_radius, 0.0, 0.0])
    points = edge_px
    for _ in range(3):
        fitted = _fit(points, camera, roll, pitch, x, focal, point_sigma_px, math.radians(settings.search_sigma_deg), settings.iterations)
        if fitted is None:
            return None
        x, info, residual_px = fitted
        spread = 1.4826 * float(np.median(np.abs(residual_px - np.median(residual_px))))
        keep = np.abs(residual_px) <= max(settings.outlier_min_px, settings.outlier_mad * spread)
        if keep.all():
            break
        points = points[keep]
        if len(points) < (1.0 - settings.max_dropped) * len(edge_px):
            return None
    rms_px = float(np.sqrt(np.mean(residual_px**2)))
    cov = np.linalg.inv(info)[3:, 3:] * max(1.0, rms_px / point_sigma_px) ** 2
    return TiltMeasurement(x[3:].copy(), cov, rms_px)


def _fit(
    edge_px: np.ndarray, camera: CameraModel, roll: float, pitch: float, x: np.ndarray, focal: float, point_sigma_px: float, search_sigma: float, iterations: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Gauss–Newton on x = (tx, ty, radius, δroll, δpitch), each point's noise ``point_sigma_px``.

    ``search_sigma`` (rad) only keeps the fit well posed where the rim says little about one direction of the tilt
    (at the image's centre): far wider than the navdata's error, it is not a prior. Returns the state, its information
    matrix and the residuals in px, or None when the fit does not converge.
    """
    sigma = point_sigma_px / focal  # on the level plane
    info = np.zeros((5, 5))
    for _ in range(iterations):
        w = to_level_plane(edge_px, camera, roll + x[3], pitch + x[4])
        w_roll = to_level_plane(edge_px, camera, roll + x[3] + _STEP_RAD, pitch + x[4])
        w_pitch = to_level_plane(edge_px, camera, roll + x[3], pitch + x[4] + _STEP_RAD)
        d = w - x[:2]
        dist = np.hypot(d[:, 0], d[:, 1])
        if not np.isfinite(dist).all() or np.any(dist <= 0.0):
            return None
        n = d / dist[:, None]
        jac = np.column_stack((-n, -np.ones(len(d)), np.sum(n * (w_roll - w), axis=1) / _STEP_RAD, np.sum(n * (w_pitch - w), axis=1) / _STEP_RAD))
        info = jac.T @ jac / sigma**2
        grad = -jac.T @ (dist - x[2]) / sigma**2
        info[3:, 3:] += np.eye(2) / search_sigma**2
        grad[3:] -= x[3:] / search_sigma**2
        try:
            x = x + np.linalg.solve(info, grad)
        except np.linalg.LinAlgError:
            return None
    w = to_level_plane(edge_px, camera, roll + x[3], pitch + x[4])
    residual_px = (np.hypot(w[:, 0] - x[0], w[:, 1] - x[1]) - x[2]) * focal
    if not (np.isfinite(x).all() and np.isfinite(residual_px).all() and x[2] > 0.0):
        return None
    return x, info, residual_px


def fuse_tilt(measurement: TiltMeasurement, roll: float, pitch: float, navdata_sigma: float, sigma_floor: float, gate_chi2: float) -> TiltFix | None:
    """The navdata tilt (σ ``navdata_sigma`` per axis) and the rim's (σ at least ``sigma_floor``) fused.

    None when they disagree beyond ``gate_chi2``: then one of them is wrong, and the rim is the likelier (an edge
    off the circle bends the fit; the navdata's error is what its σ says).
    """
    cov_rim = measurement.covariance + np.eye(2) * sigma_floor**2
    cov_nav = np.eye(2) * navdata_sigma**2
    d = measurement.correction
    chi2 = float(d @ np.linalg.solve(cov_rim + cov_nav, d))
    if not chi2 <= gate_chi2:
        return None
    cov = np.linalg.inv(np.linalg.inv(cov_rim) + np.linalg.inv(cov_nav))
    shift = cov @ np.linalg.solve(cov_rim, d)
    return TiltFix(roll + float(shift[0]), pitch + float(shift[1]), cov)
