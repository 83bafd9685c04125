"""The thesis' three high-level feature methods (§4.1.4) and its pinhole position (§4.1.6).

Each method turns low-level features into ``(centre_px, radius_px, yaw or None)``;
:func:`thesis_position` turns that into the body position the way the thesis
did: level camera, level pad, yaw zero in the rotation of eq. 4.13 (we use the
project's frames and camera offset, SPEC §1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from estimation.camera import CameraModel
from estimation.ellipse import Ellipse, EllipseFitError, fit_ellipse
from estimation.features import sample
from estimation.frames import wrap_angle
from estimation.geometry import PadGeometry


@dataclass(frozen=True)
class PlanarFeature:
    """A method's answer in the image: pad centre and radius (px), yaw of +x_L (rad, None if unknown)."""

    centre: tuple[float, float]
    radius_px: float
    yaw: float | None
    points: tuple[tuple[float, float], ...] = ()  # the corners/arrowhead used, for annotation
    axis: tuple[float, float] | None = None  # image direction of +x_L


def image_yaw(direction: np.ndarray) -> float:
    """Body yaw from the image direction (du, dv) of the pad's +x axis (SPEC §1 mounting).

    Image up is body forward and image right is body right, so +x_L appears
    at (sin ψ, −cos ψ) in (right, down) image coordinates.
    """
    return math.atan2(float(direction[0]), float(-direction[1]))


def ellipse_method(edge_points: np.ndarray) -> tuple[PlanarFeature, Ellipse] | None:
    """Centre = ellipse centre (eq. 4.1), radius = longer semi-axis (eq. 4.2); no yaw."""
    if len(edge_points) < 5:
        return None
    try:
        ellipse = fit_ellipse(edge_points)
    except EllipseFitError:
        return None
    return PlanarFeature((ellipse.cx, ellipse.cy), ellipse.radius, None), ellipse


def arrow_method(
    white_mask: np.ndarray,
    orange_corners: np.ndarray,
    orange_averages: np.ndarray,
    ideal: float,
    pad: PadGeometry,
) -> PlanarFeature | None:
    """Centre = centroid of the white H (eqs. 4.3–4.5); arrowhead = orange corner closest to the ideal average.

    Radius from the centre–arrowhead distance (eq. 4.7), yaw from its direction (eq. 4.8).
    """
    moments = cv2.moments(white_mask, binaryImage=True)
    if moments["m00"] <= 0 or len(orange_corners) == 0:
        return None
    centre = np.array([moments["m10"] / moments["m00"], moments["m01"] / moments["m00"]])
    values = sample(orange_averages, orange_corners)
    tip = orange_corners[int(np.argmin(np.abs(values - ideal)))]
    vector = tip - centre
    length = float(np.hypot(*vector))
    if length < 1.0:
        return None
    radius = length * pad.disc_radius / pad.arrow_distance
    return PlanarFeature((float(centre[0]), float(centre[1])), radius, image_yaw(vector), ((float(tip[0]), float(tip[1])),), (float(vector[0] / length), float(vector[1] / length)))


def corners_method(
    corners: np.ndarray,
    white_averages: np.ndarray,
    white_limit: float,
    pad: PadGeometry,
) -> PlanarFeature | None:
    """Algorithm 1: from the uppermost inner corner and its nearest neighbour to centre, radius, yaw.

    The yaw is only known modulo 180° (the H is symmetric), so it is wrapped to
    (−90°, 90°] as in the thesis (Fig. 5.10).
    """
    if len(corners) < 2:
        return None
    order = np.argsort(corners[:, 1])
    ca = corners[order[0]]
    others = corners[order[1:]]
    cb = others[int(np.argmin(np.hypot(*(others - ca).T)))]
    v = cb - ca
    length = float(np.hypot(*v))
    if length < 1.0:
        return None
    d_long = 2 * (pad.h_leg_offset_y - pad.h_leg_width_y / 2)
    d_short = pad.h_bar_width_x
    pm = 0.5 * (ca + cb)
    normal = np.array([-v[1], v[0]]) / length
    i_pm = float(sample(white_averages, pm[None, :])[0])
    if i_pm < white_limit:
        # The midpoint lies on the bar's edge: the pair spans the long side (along y_L).
        d_s = length * d_short / d_long
        half = d_s / 2
        axis_candidates = (normal, -normal)
    else:
        # The midpoint lies inside the white: the pair spans the short side (along x_L).
        d_s = length
        half = length * d_long / d_short / 2
        axis_candidates = (v / length, -v / length)
    # The normal pointing at the centre is the one whose candidate centre is white.
    candidates = [pm + normal * half, pm - normal * half]
    whiteness = sample(white_averages, np.array(candidates))
    centre = candidates[int(np.argmax(whiteness))]
    axis = axis_candidates[0]
    yaw = image_yaw(axis)
    if yaw > math.pi / 2 or yaw <= -math.pi / 2:
        yaw = wrap_angle(yaw + math.pi)
        axis = -axis
    radius = d_s * pad.disc_radius / d_short
    return PlanarFeature(
        (float(centre[0]), float(centre[1])), radius, yaw,
        ((float(ca[0]), float(ca[1])), (float(cb[0]), float(cb[1]))), (float(axis[0]), float(axis[1])),
    )


def thesis_position(feature: PlanarFeature, camera: CameraModel, pad: PadGeometry) -> np.ndarray:
    """Body position (x, y, z) in L by eqs. 4.9–4.14: similar triangles, level camera, yaw zero.

    Eq. 4.10/4.11 print ``R`` where the depth ``d_z`` is meant (dimensionally
    the depth is needed); we use the depth.
    """
    f = 0.5 * (camera.fx + camera.fy)
    depth = pad.disc_radius * f / feature.radius_px  # eq. 4.9
    u, v = feature.centre
    ray_c = np.array([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0]) * depth
    pad_from_camera_l = camera.r_bc @ ray_c  # level, yaw zero: R_LC = R_BC
    camera_l = -pad_from_camera_l
    return camera_l - camera.offset_vector  # eq. 4.14 with R_LB = I
