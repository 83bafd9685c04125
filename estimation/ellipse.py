"""Our own Halir–Flusser direct least-squares ellipse fit (thesis §2.1.4–2.1.5).

The fit is non-iterative: it solves the reduced 3×3 eigenproblem of eq. 2.40,
which avoids the singular scatter/constraint matrices of the naive form. Points
are centred and scaled first so the normal equations stay well conditioned at
any pixel scale (the result is mapped back; the fit is invariant to it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class EllipseFitError(ValueError):
    """The points do not determine an ellipse (too few, collinear, or a hyperbola fits better)."""


@dataclass(frozen=True, slots=True)
class Ellipse:
    """Centre (px), semi-axes (px, ``major >= minor``) and the major axis' angle (rad, from image x)."""

    cx: float
    cy: float
    major: float
    minor: float
    angle: float
    conic: tuple[float, float, float, float, float, float]  # a, b, c, d, e, f of eq. 2.11 in pixels

    @property
    def radius(self) -> float:
        """Eq. 4.2: the pad radius in pixels is the longer semi-axis."""
        return self.major


def fit_conic(points: np.ndarray) -> np.ndarray:
    """Conic ``[a, b, c, d, e, f]`` (eq. 2.11) fitting ``points`` (N×2), with 4ac − b² = 1.

    Raises :class:`EllipseFitError` when fewer than five points are given or
    they are (nearly) collinear.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] < 5:
        raise EllipseFitError(f"an ellipse needs at least 5 points, got {pts.shape[0]}")
    centre = pts.mean(axis=0)
    scale = float(np.sqrt(((pts - centre) ** 2).sum(axis=1).mean()))
    if scale <= 0.0 or not math.isfinite(scale):
        raise EllipseFitError("all points coincide")
    x = (pts[:, 0] - centre[0]) / scale
    y = (pts[:, 1] - centre[1]) / scale
    d1 = np.column_stack((x * x, x * y, y * y))  # eq. 2.23
    d2 = np.column_stack((x, y, np.ones_like(x)))
    s1 = d1.T @ d1  # eqs. 2.25–2.27
    s2 = d1.T @ d2
    s3 = d2.T @ d2
    try:
        t = -np.linalg.solve(s3, s2.T)  # a2 = T a1 (eq. 2.35)
    except np.linalg.LinAlgError:
        raise EllipseFitError("points are collinear") from None
    reduced = s1 + s2 @ t  # eq. 2.37
    # C1^{-1} for C1 = [[0,0,2],[0,-1,0],[2,0,0]] (eq. 2.29)
    m = np.vstack((reduced[2] / 2.0, -reduced[1], reduced[0] / 2.0))  # eq. 2.38
    _, vectors = np.linalg.eig(m)
    vectors = np.real(vectors)
    constraint = 4.0 * vectors[0] * vectors[2] - vectors[1] ** 2  # a1' C1 a1 > 0 selects the ellipse
    candidates = np.flatnonzero(constraint > 0)
    if candidates.size == 0:
        raise EllipseFitError("no elliptical solution (points fit a hyperbola or a line)")
    a1 = vectors[:, candidates[0]] / math.sqrt(constraint[candidates[0]])
    a2 = t @ a1
    a, b, c, d, e, f = (*a1, *a2)
    # Undo the normalisation: x = (X - x0)/s, y = (Y - y0)/s.
    x0, y0, s = centre[0], centre[1], scale
    A, B, C = a / s**2, b / s**2, c / s**2
    D = -2 * A * x0 - B * y0 + d / s
    E = -2 * C * y0 - B * x0 + e / s
    F = A * x0**2 + B * x0 * y0 + C * y0**2 - d * x0 / s - e * y0 / s + f
    conic = np.array([A, B, C, D, E, F])
    norm = math.sqrt(max(4 * A * C - B * B, 1e-300))
    # Eigenvectors have no sign; fix a > 0 so the centre value F(x0, y0) is negative.
    return conic / norm if A > 0 else -conic / norm


def ellipse_from_conic(conic: np.ndarray) -> Ellipse:
    """Centre and axes of eqs. 2.44–2.45 (and the orientation) from conic parameters."""
    a, b, c, d, e, f = (float(v) for v in conic)
    den = b * b - 4 * a * c
    if den >= 0:
        raise EllipseFitError("the conic is not an ellipse")
    cx = (2 * c * d - b * e) / den
    cy = (2 * a * e - b * d) / den
    root = math.sqrt((a - c) ** 2 + b * b)
    num = 2 * (a * e * e + c * d * d - b * d * e + den * f)
    if num <= 0:
        raise EllipseFitError("the conic is an imaginary ellipse")
    l1 = -math.sqrt(num * (a + c + root)) / den
    l2 = -math.sqrt(num * (a + c - root)) / den
    major, minor = max(l1, l2), min(l1, l2)
    # angle of the major axis from the image x axis
    if b == 0:
        angle = 0.0 if a <= c else math.pi / 2
    else:
        angle = math.atan2(c - a - root, b)
    return Ellipse(cx, cy, major, minor, angle % math.pi, (a, b, c, d, e, f))


def fit_ellipse(points: np.ndarray) -> Ellipse:
    """Fit an ellipse to image points (N×2, pixels); see :func:`fit_conic`."""
    return ellipse_from_conic(fit_conic(points))


def algebraic_residuals(conic: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Sampson distance (≈ geometric distance, px) of each point to the conic."""
    a, b, c, d, e, f = conic
    x, y = points[:, 0], points[:, 1]
    value = a * x * x + b * x * y + c * y * y + d * x + e * y + f
    gx = 2 * a * x + b * y + d
    gy = b * x + 2 * c * y + e
    return value / np.maximum(np.hypot(gx, gy), 1e-12)
