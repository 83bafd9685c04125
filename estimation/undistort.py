"""Undistort feature points (not whole images) for a camera profile with lens distortion.

Note for the vision pipeline: call :func:`undistort_points` on the pixel
coordinates of the features you measure (ellipse edge points, H corners, the
arrow tip) *before* fitting or back-projecting them, then treat them as pixels
of an ideal pinhole camera with the same ``K``. Remapping the whole image would
cost a full-frame resample per frame and blur the edges the detectors rely
on; a few hundred points cost microseconds. A profile with no distortion
coefficients is returned unchanged, so the call is free for the simulator.
"""

from __future__ import annotations

import cv2
import numpy as np

from estimation.camera import CameraModel


def has_distortion(camera: CameraModel) -> bool:
    """True when the profile's distortion coefficients would move any point."""
    return any(abs(c) > 0.0 for c in camera.distortion)


def undistort_points(points_px: np.ndarray, camera: CameraModel, iterations: int = 40) -> np.ndarray:
    """Map distorted pixels to where an ideal pinhole with the same K would see them.

    ``points_px`` is any array whose last axis is (u, v); the result has the
    same shape, float64. ``iterations`` bounds OpenCV's fixed-point inversion
    of the distortion polynomial (its default of 5 leaves up to 0.7 px in the
    corners of a wide barrel lens; 40 converges to well under 0.001 px).
    """
    points = np.asarray(points_px, dtype=np.float64)
    if points.shape[-1] != 2:
        raise ValueError(f"points_px must end in an axis of 2 (u, v), got shape {points.shape}")
    if points.size == 0 or not has_distortion(camera):
        return points.copy()
    flat = points.reshape(-1, 1, 2)
    k = camera.matrix
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, iterations, 1e-10)
    ideal = cv2.undistortPoints(flat, k, camera.dist_coeffs, None, None, k, criteria)
    return ideal.reshape(points.shape)


def distort_points(points_px: np.ndarray, camera: CameraModel) -> np.ndarray:
    """Inverse of :func:`undistort_points`: ideal pinhole pixels → pixels the real lens records.

    Renderers and tests use it to place features exactly where the lens would.
    """
    points = np.asarray(points_px, dtype=np.float64)
    if points.shape[-1] != 2:
        raise ValueError(f"points_px must end in an axis of 2 (u, v), got shape {points.shape}")
    if points.size == 0 or not has_distortion(camera):
        return points.copy()
    k = camera.matrix
    normalised = (points.reshape(-1, 2) - (camera.cx, camera.cy)) / (camera.fx, camera.fy)
    rays = np.hstack([normalised, np.ones((len(normalised), 1))])
    projected, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k, camera.dist_coeffs)
    return projected.reshape(points.shape)
