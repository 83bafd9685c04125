"""Rotations between the FLU frames of SPEC §1 (pad L, body B, camera C)."""

from __future__ import annotations

import math

import numpy as np


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_to_pad(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R_LB = Rz(yaw) · Ry(pitch) · Rx(roll): body vectors expressed in the pad frame."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def euler_from_rotation(r_lb: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`body_to_pad`: (roll, pitch, yaw) in radians."""
    pitch = math.asin(max(-1.0, min(1.0, -float(r_lb[2, 0]))))
    roll = math.atan2(float(r_lb[2, 1]), float(r_lb[2, 2]))
    yaw = math.atan2(float(r_lb[1, 0]), float(r_lb[0, 0]))
    return roll, pitch, yaw


def wrap_angle(angle: float) -> float:
    """Wrap to (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped
