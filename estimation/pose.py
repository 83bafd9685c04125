"""From pixels to the body pose in the pad frame (thesis §4.1.6, made exact).

The thesis assumed a level camera and a level pad. We instead rotate every
bearing ray by the navdata roll and pitch into a *level, yaw-free* frame Y
(``R_YB = Ry(pitch)·Rx(roll)``; L is Y turned by the unknown yaw). On the
virtual level image plane of Y (coordinates ``w = r_xy / -r_z``) the pad
plane maps by a pure similarity::

    w = s · Rz(-yaw) · P_L + t,      s = 1 / h,   t = -s · c_Y

(h the camera height above the pad, c_Y the camera position in Y). So the
disc edge is an exact circle of radius ``s·R`` about ``t`` and every pad
point feature is a linear function of ``(α, β, tx, ty) = (s cos ψ, s sin ψ, t)``.
One small weighted least-squares problem then fuses all features; the pixels
themselves are never rotated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from estimation.camera import CameraModel
from estimation.frames import rot_x, rot_y, wrap_angle


class PoseSolveError(ValueError):
    """The features do not determine a pose (too few, degenerate, or diverged)."""


# --------------------------------------------------------------------------- rays


def normalized_points(pixels: np.ndarray, camera: CameraModel) -> np.ndarray:
    """Undistorted normalised image coordinates (x/z, y/z) of pixels (N×2)."""
    pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if camera.distortion and np.any(camera.dist_coeffs):
        return cv2.undistortPoints(pts.reshape(-1, 1, 2), camera.matrix, camera.dist_coeffs).reshape(-1, 2)
    out = np.empty_like(pts)
    out[:, 0] = (pts[:, 0] - camera.cx) / camera.fx
    out[:, 1] = (pts[:, 1] - camera.cy) / camera.fy
    return out


def level_rotation(roll: float, pitch: float, camera: CameraModel) -> np.ndarray:
    """R_YC: camera vectors expressed in the level, yaw-free frame Y (read-only; one frame asks for it often)."""
    return _level_rotation(float(roll), float(pitch), camera)


@lru_cache(maxsize=16)
def _level_rotation(roll: float, pitch: float, camera: CameraModel) -> np.ndarray:
    r = rot_y(pitch) @ rot_x(roll) @ camera.r_bc
    r.flags.writeable = False
    return r


def to_level_plane(pixels: np.ndarray, camera: CameraModel, roll: float, pitch: float) -> np.ndarray:
    """Pixels → coordinates on the level virtual image plane of frame Y (N×2).

    Rays pointing at or above the horizon cannot meet the pad and come back as NaN.
    """
    n = normalized_points(pixels, camera)
    r = level_rotation(roll, pitch, camera)
    rays = n @ r[:, :2].T + r[:, 2]
    down = -rays[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        w = rays[:, :2] / down[:, None]
    w[down <= 1e-6] = np.nan
    return w


def from_level_plane(w: np.ndarray, camera: CameraModel, roll: float, pitch: float) -> np.ndarray:
    """Inverse of :func:`to_level_plane`: level-plane coordinates → pixels (no distortion model)."""
    w = np.asarray(w, dtype=np.float64).reshape(-1, 2)
    r = level_rotation(roll, pitch, camera)
    rays = w @ r[:2, :] - r[2, :]  # R_YC^T (w, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = rays[:, 0] / rays[:, 2]
        y = rays[:, 1] / rays[:, 2]
    pix = np.empty((len(w), 2))
    pix[:, 0] = camera.fx * x + camera.cx
    pix[:, 1] = camera.fy * y + camera.cy
    if camera.distortion and np.any(camera.dist_coeffs):
        pts = np.column_stack((x, y, np.ones_like(x)))
        pix = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), camera.matrix, camera.dist_coeffs)[0].reshape(-1, 2)
    pix[rays[:, 2] <= 1e-9] = np.nan
    return pix


def project_pad_points(points_xy: np.ndarray, camera: CameraModel, position: np.ndarray, r_lb: np.ndarray) -> np.ndarray:
    """Pixels of pad-plane points (N×2, metres in L) seen from a body pose; for annotation and tests."""
    pts = np.column_stack((np.asarray(points_xy, float).reshape(-1, 2), np.zeros(len(points_xy))))
    r_lc = r_lb @ camera.r_bc
    centre = np.asarray(position, float) + r_lb @ camera.offset_vector
    cam = (pts - centre) @ r_lc
    pix, _ = cv2.projectPoints(cam, np.zeros(3), np.zeros(3), camera.matrix, camera.dist_coeffs)
    return pix.reshape(-1, 2)


# --------------------------------------------------------------------------- the similarity


@dataclass(frozen=True)
class Similarity:
    """Pad plane → level image plane: ``w = s·Rz(-yaw)·P + t``, with its 4×4 covariance over (s, yaw, tx, ty)."""

    scale: float
    yaw: float
    tx: float
    ty: float
    covariance: np.ndarray
    rms: float  # weighted RMS residual, in units of the a-priori sigma

    def apply(self, points_xy: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        p = np.asarray(points_xy, float).reshape(-1, 2)
        return self.scale * np.column_stack((c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1])) + (self.tx, self.ty)

    def invert(self, w: np.ndarray) -> np.ndarray:
        """Level-plane coordinates → pad-plane points in L."""
        q = (np.asarray(w, float).reshape(-1, 2) - (self.tx, self.ty)) / self.scale
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.column_stack((c * q[:, 0] - s * q[:, 1], s * q[:, 0] + c * q[:, 1]))


def fit_circle(
    w: np.ndarray, radius_m: float, weights: np.ndarray | None = None, iterations: int = 6, initial: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Geometric circle fit on the level plane: ``|w - t| = s·R``.

    Returns ``(params (s, tx, ty), residuals)``. Starts from the algebraic
    (Kåsa) solution, then Gauss–Newton on the true distances.
    """
    w = np.asarray(w, float)
    if len(w) < 3:
        raise PoseSolveError("a circle needs at least 3 edge points")
    wt = np.ones(len(w)) if weights is None else np.asarray(weights, float)
    if initial is not None:
        params = np.array(initial, dtype=float)
    else:
        a = np.column_stack((w[:, 0], w[:, 1], np.ones(len(w))))
        b = (w**2).sum(axis=1)
        if weights is not None:
            a, b = a * wt[:, None], b * wt
        try:
            # Normal equations: level-plane coordinates are O(1), so this 3×3 system is well conditioned.
            sol = _solve3(a.T @ a, a.T @ b)
        except np.linalg.LinAlgError:
            raise PoseSolveError("edge points do not lie on a circle") from None
        tx, ty = sol[0] / 2, sol[1] / 2
        r2 = sol[2] + tx * tx + ty * ty
        if not r2 > 0:
            raise PoseSolveError("edge points do not lie on a circle")
        params = np.array([math.sqrt(r2) / radius_m, tx, ty])
    jac = np.empty((len(w), 3))
    jac[:, 0] = -radius_m
    d = np.empty_like(w)
    for _ in range(iterations):
        np.subtract(w, params[1:], out=d)
        dist = np.hypot(d[:, 0], d[:, 1])
        res = dist - params[0] * radius_m
        np.divide(d, -np.maximum(dist, 1e-12)[:, None], out=jac[:, 1:])
        jw = jac if weights is None else jac * wt[:, None]
        rw = res if weights is None else res * wt
        try:
            step = _solve3(jw.T @ jw, -(jw.T @ rw))
        except np.linalg.LinAlgError:
            raise PoseSolveError("edge points do not determine a circle") from None
        params = params + step
        if np.abs(step).max() < 1e-7 * abs(params[0]) * radius_m:  # ~1e-7 of the radius: far below the noise
            break
    d = w - params[1:]
    res = np.hypot(d[:, 0], d[:, 1]) - params[0] * radius_m
    if not (params[0] > 0 and np.all(np.isfinite(params))):
        raise PoseSolveError("circle fit diverged")
    return params, res


def _solve3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a 3×3 system by cofactors (numpy's general solver costs several times this arithmetic).

    Raises ``np.linalg.LinAlgError`` for a singular matrix, as ``np.linalg.solve`` does.
    """
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a.tolist()
    b0, b1, b2 = b.tolist()
    c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    if det == 0.0 or not math.isfinite(det):
        raise np.linalg.LinAlgError("singular 3x3 system")
    c10, c11, c12 = a02 * a21 - a01 * a22, a00 * a22 - a02 * a20, a01 * a20 - a00 * a21
    c20, c21, c22 = a01 * a12 - a02 * a11, a02 * a10 - a00 * a12, a00 * a11 - a01 * a10
    return np.array([c00 * b0 + c10 * b1 + c20 * b2, c01 * b0 + c11 * b1 + c21 * b2, c02 * b0 + c12 * b1 + c22 * b2]) / det


def solve_similarity(
    model_xy: np.ndarray,
    points_w: np.ndarray,
    point_sigma: float,
    edge_w: np.ndarray,
    edge_radius_m: float,
    edge_sigma: float,
    initial: Similarity | None = None,
    iterations: int = 8,
) -> Similarity:
    """Weighted Gauss–Newton over (α, β, tx, ty) using point matches and disc edge points together.

    ``model_xy`` (N×2, pad frame) ↔ ``points_w`` (N×2, level plane) need at
    least two distinct points, or one point plus a disc edge. Sigmas are in
    level-plane units (pixels / f).
    """
    model_xy = np.asarray(model_xy, float).reshape(-1, 2)
    points_w = np.asarray(points_w, float).reshape(-1, 2)
    edge_w = np.asarray(edge_w, float).reshape(-1, 2)
    n_pts, n_edge = len(model_xy), len(edge_w)
    if n_pts + (1 if n_edge >= 5 else 0) < 2 or n_pts == 0:
        raise PoseSolveError("the full planar pose needs two point features, or one and the disc edge")
    if initial is None:
        if n_pts >= 2:
            initial = similarity_from_points(model_xy, points_w)
        else:
            raise PoseSolveError("no starting pose for one point feature")
    q = np.array([initial.scale * math.cos(initial.yaw), initial.scale * math.sin(initial.yaw), initial.tx, initial.ty])
    point_jac = _point_jacobian(model_xy, point_sigma)  # the point residuals are linear in q: one Jacobian
    point_normal = point_jac.T @ point_jac
    for _ in range(iterations):
        normal, gradient, _ = _normal_equations(q, model_xy, points_w, point_jac, point_normal, point_sigma, edge_w, edge_radius_m, edge_sigma)
        try:
            step = np.linalg.solve(normal, -gradient)
        except np.linalg.LinAlgError:
            raise PoseSolveError("features are degenerate (singular normal matrix)") from None
        q = q + step
        if np.abs(step).max() < 1e-10 * max(1.0, abs(q[:2]).max()):
            break
    normal, _, squares = _normal_equations(q, model_xy, points_w, point_jac, point_normal, point_sigma, edge_w, edge_radius_m, edge_sigma)
    dof = max(1, 2 * n_pts + n_edge - 4)
    rms = float(np.sqrt(squares / dof))
    try:
        cov_q = np.linalg.inv(normal) * max(1.0, rms) ** 2
    except np.linalg.LinAlgError:
        raise PoseSolveError("features are degenerate (singular normal matrix)") from None
    alpha, beta = q[0], q[1]
    scale = math.hypot(alpha, beta)
    if not scale > 0:
        raise PoseSolveError("planar pose diverged")
    # (α, β) → (s, ψ)
    d = np.array([[alpha / scale, beta / scale], [-beta / scale**2, alpha / scale**2]])
    jq = np.eye(4)
    jq[:2, :2] = d
    cov = jq @ cov_q @ jq.T
    return Similarity(scale, math.atan2(beta, alpha), float(q[2]), float(q[3]), cov, rms)


def _point_jacobian(model_xy: np.ndarray, point_sigma: float) -> np.ndarray:
    """∂(u residuals; v residuals)/∂(α, β, tx, ty) of the point matches, already divided by their sigma."""
    n = len(model_xy)
    jac = np.zeros((2 * n, 4))
    px, py = model_xy[:, 0], model_xy[:, 1]
    jac[:n, 0], jac[:n, 1], jac[:n, 2] = px, py, 1.0
    jac[n:, 0], jac[n:, 1], jac[n:, 3] = py, -px, 1.0
    return jac / point_sigma


def _normal_equations(q, model_xy, points_w, point_jac, point_normal, point_sigma, edge_w, edge_radius_m, edge_sigma):
    """(JᵀJ, Jᵀr, rᵀr) of the weighted residuals at q, without stacking the full Jacobian."""
    alpha, beta, tx, ty = q
    normal = point_normal.copy()
    px, py = model_xy[:, 0], model_xy[:, 1]
    res = np.concatenate((alpha * px + beta * py + tx - points_w[:, 0], -beta * px + alpha * py + ty - points_w[:, 1])) / point_sigma
    gradient = point_jac.T @ res
    squares = float(res @ res)
    if len(edge_w):
        s = math.hypot(alpha, beta)
        d = edge_w - (tx, ty)
        dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        edge_res = (dist - s * edge_radius_m) / edge_sigma
        js = edge_radius_m / max(s, 1e-12)
        je = np.empty((len(d), 4))
        je[:, 0] = -js * alpha / edge_sigma
        je[:, 1] = -js * beta / edge_sigma
        np.divide(d, -dist[:, None] * edge_sigma, out=je[:, 2:])
        normal += je.T @ je
        gradient += je.T @ edge_res
        squares += float(edge_res @ edge_res)
    return normal, gradient, squares


def similarity_from_points(model_xy: np.ndarray, points_w: np.ndarray) -> Similarity:
    """Closed-form least-squares similarity from two or more matches (no iterations, no covariance)."""
    mc, wc = model_xy.mean(axis=0), points_w.mean(axis=0)
    p, w = model_xy - mc, points_w - wc
    denom = float((p**2).sum())
    if denom <= 1e-18:
        raise PoseSolveError("point features coincide")
    alpha = float((p[:, 0] * w[:, 0] + p[:, 1] * w[:, 1]).sum()) / denom
    beta = float((p[:, 1] * w[:, 0] - p[:, 0] * w[:, 1]).sum()) / denom
    tx = wc[0] - (alpha * mc[0] + beta * mc[1])
    ty = wc[1] - (-beta * mc[0] + alpha * mc[1])
    scale = math.hypot(alpha, beta)
    if scale <= 0:
        raise PoseSolveError("point features coincide")
    return Similarity(scale, math.atan2(beta, alpha), tx, ty, np.eye(4), 0.0)


# --------------------------------------------------------------------------- body pose


def body_pose(
    scale: float,
    yaw: float,
    tx: float,
    ty: float,
    roll: float,
    pitch: float,
    camera: CameraModel,
) -> np.ndarray:
    """(x, y, z, yaw) of the body in L from the level-plane similarity and the attitude."""
    height = 1.0 / scale
    c, s = math.cos(yaw), math.sin(yaw)
    cx, cy = -tx * height, -ty * height  # camera position in Y
    lever = _attitude_terms(float(roll), float(pitch), camera)[0]  # R_YB · offset; R_LB · offset = Rz(yaw) · lever
    x = c * cx - s * cy - (c * lever[0] - s * lever[1])
    y = s * cx + c * cy - (s * lever[0] + c * lever[1])
    return np.array([x, y, height - lever[2], wrap_angle(yaw)])


@lru_cache(maxsize=16)
def _attitude_terms(roll: float, pitch: float, camera: CameraModel) -> tuple[tuple[float, float, float], ...]:
    """The camera lever arm turned by the tilt, and its derivatives by roll and pitch (one frame's constants).

    As Python floats: their users do scalar arithmetic with them, which numpy scalars make several times slower.
    """
    off = camera.offset_vector
    ry, rx = rot_y(pitch), rot_x(roll)
    dx = np.array([[0.0, 0.0, 0.0], [0.0, -math.sin(roll), -math.cos(roll)], [0.0, math.cos(roll), -math.sin(roll)]])
    dy = np.array([[-math.sin(pitch), 0.0, math.cos(pitch)], [0.0, 0.0, 0.0], [-math.cos(pitch), 0.0, -math.sin(pitch)]])
    return tuple(tuple(t.tolist()) for t in (ry @ rx @ off, ry @ dx @ off, dy @ rx @ off))


def body_pose_with_covariance(
    sim: Similarity,
    roll: float,
    pitch: float,
    attitude_covariance: np.ndarray,
    camera: CameraModel,
    yaw_observed: bool,
    yaw_sigma_assumed: float,
    pad_radius: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Body pose and its 4×4 covariance, propagating the similarity's and the attitude's uncertainty.

    A tilt error turns every ray, so the whole pad moves on the level plane (by ``1 + w²`` along the tilt at
    level-plane point ``w``, by ``wx·wy`` across it), and off the image centre it also changes size: at the
    image's edge a 0.3° tilt error alone is a 0.4 % height error. :func:`tilt_sensitivity` measures both on the
    pad's outline (``pad_radius``, where its rim is); the camera's lever arm turns with the tilt too.
    ``attitude_covariance``: the roll and pitch's 2×2 (rad²), the navdata's or the rim's fused with it.
    """
    base = body_pose(sim.scale, sim.yaw, sim.tx, sim.ty, roll, pitch, camera)
    jac = pose_jacobian(sim, roll, pitch, camera)

    cov_in = np.array(sim.covariance, dtype=float)
    if not yaw_observed:
        cov_in[1, :] = 0.0
        cov_in[:, 1] = 0.0
        cov_in[1, 1] = yaw_sigma_assumed**2
    cov = jac[:, :4] @ cov_in @ jac[:, :4].T
    tilt_jac = jac[:, :4] @ tilt_sensitivity(sim, pitch, pad_radius) + jac[:, 4:]
    cov += tilt_jac @ attitude_covariance @ tilt_jac.T
    return base, cov


_RIM_DIRECTIONS = np.column_stack((np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)))


@lru_cache(maxsize=16)
def _rim_points(pad_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """x and y of the eight outline points :func:`tilt_sensitivity` refits on (read-only; one pad asks for them often)."""
    points = (_RIM_DIRECTIONS[:, 0] * pad_radius, _RIM_DIRECTIONS[:, 1] * pad_radius)
    for p in points:
        p.flags.writeable = False
    return points


def tilt_sensitivity(sim: Similarity, pitch: float, pad_radius: float) -> np.ndarray:
    """∂(s, yaw, tx, ty) / ∂(roll, pitch): how the level-plane similarity moves when the tilt used to level the
    pixels is off, refitted on the pad's outline (radius ``pad_radius``).

    Levelling with ``R_YC = Ry(pitch)·Rx(roll)·R_BC`` turns a ray r = (w, -1) of frame Y by ``a × r`` per radian,
    ``a = Ry(pitch)·x̂`` for roll and ``ŷ`` for pitch, so w moves by ``d_xy + w·d_z`` (d = a × r); the closed-form
    similarity is linear in the points it is fitted to. Neither the roll nor the camera enters: the rays are already
    in Y.
    """
    px, py = _rim_points(pad_radius)
    alpha, beta = sim.scale * math.cos(sim.yaw), sim.scale * math.sin(sim.yaw)
    tx, ty = float(sim.tx), float(sim.ty)
    denom = 8 * pad_radius**2
    # Eight points and two axes: Python floats, element by element the arithmetic numpy would do, at a fraction of
    # the cost of a dozen ufunc calls on arrays this small. The sums and dot products below stay numpy's.
    outline = list(zip(px.tolist(), py.tolist()))
    wx = [alpha * x + beta * y + tx for x, y in outline]
    wy = [-beta * x + alpha * y + ty for x, y in outline]
    rows_x, rows_y = [], []
    for ax, ay, az in ((math.cos(pitch), 0.0, -math.sin(pitch)), (0.0, 1.0, 0.0)):  # roll's axis Ry(pitch)·x̂, pitch's ŷ
        dz = [ax * v - ay * u for u, v in zip(wx, wy)]  # d = a × (wx, wy, -1)
        rows_x.append([-ay - az * v + u * d for u, v, d in zip(wx, wy, dz)])
        rows_y.append([az * u + ax + v * d for u, v, d in zip(wx, wy, dz)])
    dwx, dwy = np.array(rows_x), np.array(rows_y)
    # The means of both axes' rows at once: a row's sum is the one a row alone gets.
    mean_x, mean_y = (dwx.sum(axis=1) / len(px)).tolist(), (dwy.sum(axis=1) / len(px)).tolist()
    columns = []
    for row_x, row_y, shift_x, shift_y in zip(dwx, dwy, mean_x, mean_y):
        d_alpha = (float(px @ row_x) + float(py @ row_y)) / denom
        d_beta = (float(py @ row_x) - float(px @ row_y)) / denom
        columns.append(((alpha * d_alpha + beta * d_beta) / sim.scale, (alpha * d_beta - beta * d_alpha) / sim.scale**2, shift_x, shift_y))
    return np.array(list(zip(*columns)))


def pose_jacobian(sim: Similarity, roll: float, pitch: float, camera: CameraModel) -> np.ndarray:
    """∂(x, y, z, yaw) / ∂(s, yaw, tx, ty, roll, pitch) of :func:`body_pose`, analytically."""
    s, yaw, tx, ty = sim.scale, sim.yaw, sim.tx, sim.ty
    h = 1.0 / s
    c, sn = math.cos(yaw), math.sin(yaw)
    lever, d_roll, d_pitch = _attitude_terms(float(roll), float(pitch), camera)
    jac = np.zeros((4, 6))
    # ∂/∂s: Rz · (tx h², ty h², -h²)
    jac[0, 0], jac[1, 0], jac[2, 0] = (c * tx - sn * ty) * h * h, (sn * tx + c * ty) * h * h, -h * h
    # ∂/∂ψ: dRz · (c_Y - lever) (camera position and lever arm turn)
    ax, ay = -tx * h - lever[0], -ty * h - lever[1]
    jac[0, 1], jac[1, 1], jac[3, 1] = -sn * ax - c * ay, c * ax - sn * ay, 1.0
    jac[0, 2], jac[1, 2] = -h * c, -h * sn
    jac[0, 3], jac[1, 3] = h * sn, -h * c
    for col, d in ((4, d_roll), (5, d_pitch)):
        jac[0, col], jac[1, col], jac[2, col] = -(c * d[0] - sn * d[1]), -(sn * d[0] + c * d[1]), -d[2]
    return jac
