"""Keep the pad in the bottom camera's view while the autonomous landing flies.

The AR.Drone tilts to move and to hold against the wind, and its camera
tilts with it: pitching forward swings the view backward. At 25° (what a
drone needs outdoors) the tilt is the size of the camera's narrower
half-angle, so two things keep the pad in view:

- the nose is turned across the steady tilt (the wind's), so that tilt
  lies along the image's wide axis, and
- each command's tilt is kept inside a window where the pad stays a margin
  inside the image, given its bearing from the drone and the height (never
  narrower than the steady tilt needs: holding against the wind comes first,
  and not applied when the pad is already near the edge level: a short loss
  is ridden out on the estimate).

Angles are radians; the body frame is FLU, positive pitch noses down (moves
forward), positive roll tilts right (moves right), as in ``daemon.control.pid``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from daemon.control.pid import Move, body_from_pad_xy
from estimation.camera import CameraModel
from estimation.frames import wrap_angle


@dataclass(frozen=True, slots=True)
class CameraView:
    """Half-angles (rad) of the camera's view from its axis along the body's x (forward) and y (left), and where
    the camera sits on the body (m, body frame: a camera ahead of the centre sees the pad behind sooner)."""

    half_x: float
    half_y: float
    offset: tuple[float, float, float]

    @classmethod
    def of(cls, camera: CameraModel) -> "CameraView":
        """From the intrinsics and the mounting (whichever image axis the body's x lies along)."""
        along_columns = (min(camera.cx, camera.width - camera.cx) / camera.fx, min(camera.cy, camera.height - camera.cy) / camera.fy)
        body_x_in_camera = camera.r_bc.T @ np.array([1.0, 0.0, 0.0])
        x_along_rows = abs(body_x_in_camera[1]) >= abs(body_x_in_camera[0])
        half_columns, half_rows = (math.atan(v) for v in along_columns)
        halves = (half_rows, half_columns) if x_along_rows else (half_columns, half_rows)
        return cls(*halves, camera.offset)


@dataclass(frozen=True, slots=True)
class TiltWindow:
    """Allowed pitch and roll (rad, each (low, high)); None on an axis where no limit applies."""

    pitch: tuple[float, float] | None
    roll: tuple[float, float] | None


def tilt_window(view: CameraView, pad_ahead: float, pad_left: float, height: float, pad_radius: float, margin: float, tilt_max: float) -> TiltWindow:
    """Tilts that keep the pad ``margin`` inside the image, the pad ``pad_ahead``/``pad_left`` m from the body's
    centre (body axes, level) and ``height`` m below it.

    Pitching by θ swings the view back by θ, so the pad ahead at bearing β is seen at β + θ; rolling right by φ
    swings it left, so a pad at β to the left is seen at β − φ. The whole disc is kept in view where it fits,
    and its centre within the inner half of the view where it does not (low down). Each axis is treated on its
    own; a tilt about the other one (up to ``tilt_max``) stretches the image by up to 1/cos, which the allowed
    angle leaves room for.
    """
    ox, oy, oz = view.offset
    pad_ahead, pad_left, height = pad_ahead - ox, pad_left - oy, max(height + oz, 0.05)  # from the camera
    disc = math.atan(pad_radius / height)

    def axis(half: float, bearing: float, sign: float) -> tuple[float, float] | None:
        allowed = math.atan(math.tan(max(half - margin - disc, 0.5 * half)) * math.cos(tilt_max))
        if abs(bearing) > allowed:
            return None  # already near the edge level: nothing to keep, the estimate rides it out
        lo, hi = sign * (-allowed - bearing), sign * (allowed - bearing)
        return (min(lo, hi), max(lo, hi))

    return TiltWindow(axis(view.half_x, math.atan2(pad_ahead, height), 1.0), axis(view.half_y, math.atan2(pad_left, height), -1.0))


class ViewKeeper:
    """Turns the nose across the steady tilt and bounds each command's tilt by the view (see the module)."""

    def __init__(self, view: CameraView, tilt_max: float, pad_radius: float, margin: float, tilt_time_s: float, yaw_min_tilt: float, yaw_rate: float) -> None:
        self.view = view
        self.tilt_max = tilt_max  # rad at a PCMD of ±1
        self.pad_radius = pad_radius
        self.margin = margin
        self.tilt_time_s = tilt_time_s
        self.yaw_min_tilt = yaw_min_tilt
        self.yaw_rate = yaw_rate  # rad/s the yaw set-point turns at most
        self.steady = np.zeros(2)  # low-passed commanded tilt in the pad frame (x, y components, rad)
        self._yaw: float | None = None
        self._yaw_t: float | None = None
        self._t: float | None = None

    def reset(self) -> None:
        self.steady = np.zeros(2)
        self._yaw = self._yaw_t = self._t = None

    def yaw(self, t: float, current_yaw: float) -> float:
        """The yaw set-point: turning (at ``yaw_rate``) to put the nose across the steady tilt, the nearer of the
        two ways; with no tilt worth it, where the nose already is."""
        if self._yaw is None or self._yaw_t is None:
            self._yaw, self._yaw_t = current_yaw, t
        dt = min(max(t - self._yaw_t, 0.0), 0.2)
        self._yaw_t = t
        if float(np.hypot(*self.steady)) >= self.yaw_min_tilt:
            across = math.atan2(self.steady[1], self.steady[0]) + math.pi / 2
            target = min((across, across + math.pi), key=lambda yaw: abs(wrap_angle(yaw - self._yaw)))
            turn = wrap_angle(target - self._yaw)
            self._yaw = wrap_angle(self._yaw + max(-self.yaw_rate * dt, min(self.yaw_rate * dt, turn)))
        return self._yaw

    def turn_frame(self, angle: float) -> None:
        """The pad frame turned by ``angle`` (an estimator's restart): the steady tilt and the yaw set-point with it."""
        c, s = math.cos(angle), math.sin(angle)
        self.steady = np.array([c * self.steady[0] - s * self.steady[1], s * self.steady[0] + c * self.steady[1]])
        if self._yaw is not None:
            self._yaw = wrap_angle(self._yaw + angle)

    def look_offset(self, height: float) -> np.ndarray:
        """Where to put the body, from the point the camera should look at (pad or search frame, m): tilted by
        the steady tilt θ toward u, the camera looks h·tan θ the other way, so the body goes h·tan θ toward u."""
        tilt = float(np.hypot(*self.steady))
        if tilt < 1e-6:
            return np.zeros(2)
        return self.steady / tilt * max(height, 0.0) * math.tan(tilt)

    def limit(self, t: float, move: Move, position: np.ndarray, yaw: float) -> Move:
        """``move`` with its tilt kept inside the view's window (never tighter than the steady tilt); records the
        commanded tilt into the steady tilt."""
        pitch, roll = move.pitch * self.tilt_max, move.roll * self.tilt_max
        steady_forward, steady_left = body_from_pad_xy(float(self.steady[0]), float(self.steady[1]), yaw)
        steady_pitch, steady_roll = steady_forward, -steady_left  # tilt toward +x is pitch, toward +y is −roll
        ahead, left = body_from_pad_xy(-float(position[0]), -float(position[1]), yaw)  # the pad from the drone
        window = tilt_window(self.view, ahead, left, float(position[2]), self.pad_radius, self.margin, self.tilt_max)
        if window.pitch is not None:
            pitch = min(max(pitch, min(window.pitch[0], steady_pitch)), max(window.pitch[1], steady_pitch))
        if window.roll is not None:
            roll = min(max(roll, min(window.roll[0], steady_roll)), max(window.roll[1], steady_roll))
        self.record(t, Move(roll / self.tilt_max, pitch / self.tilt_max, move.gaz, move.yaw), yaw)
        return Move(roll / self.tilt_max, pitch / self.tilt_max, move.gaz, move.yaw)

    def record(self, t: float, move: Move, yaw: float) -> None:
        """Fold a command's tilt into the steady tilt (pad or search frame, whichever ``yaw`` is in)."""
        pitch, roll = move.pitch * self.tilt_max, move.roll * self.tilt_max
        dt = 0.0 if self._t is None else min(max(t - self._t, 0.0), 0.2)
        self._t = t
        c, s = math.cos(yaw), math.sin(yaw)
        forward, left = pitch, -roll
        command = np.array([c * forward - s * left, s * forward + c * left])  # body → pad frame
        self.steady += (command - self.steady) * (1.0 - math.exp(-dt / self.tilt_time_s))
