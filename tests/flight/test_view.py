"""Keeping the pad in the bottom camera's view: the tilt window and the nose across the steady tilt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daemon.control.pid import Move
from daemon.control.view import CameraView, ViewKeeper, tilt_window
from drivers.simulator.ship import rotation_rpy


def _disc_in_image(camera, body_pad, height, roll, pitch, radius, margin_px=0.0):
    """Project the pad's rim (real camera model and mounting) for a body ``height`` above it, tilted by
    (roll, pitch), the pad centre at ``body_pad`` (ahead, left) from the body: all rim points inside the image?"""
    r_lb = rotation_rpy(roll, pitch, 0.0)
    centre = np.array([0.0, 0.0, height]) + r_lb @ camera.offset_vector  # camera centre, body at (0, 0, height)
    r_lc = r_lb @ camera.r_bc
    inside = []
    for a in np.linspace(0.0, 2 * math.pi, 24, endpoint=False):
        point = np.array([body_pad[0] + radius * math.cos(a), body_pad[1] + radius * math.sin(a), 0.0])
        pc = r_lc.T @ (point - centre)
        u, v = camera.fx * pc[0] / pc[2] + camera.cx, camera.fy * pc[1] / pc[2] + camera.cy
        inside.append(pc[2] > 0 and margin_px <= u <= camera.width - margin_px and margin_px <= v <= camera.height - margin_px)
    return all(inside)


def test_camera_view_half_angles_follow_the_mounting(settings):
    camera = settings.camera("sim")
    view = CameraView.of(camera)
    assert view.half_x == pytest.approx(math.atan(camera.cy / camera.fy))  # the nose at the image's top: x along the rows
    assert view.half_y == pytest.approx(math.atan(camera.cx / camera.fx))


def test_every_tilt_inside_the_window_keeps_the_disc_in_the_image(settings):
    camera = settings.camera("sim")
    view = CameraView.of(camera)
    radius, tilt_max = settings.pad.disc_radius, math.radians(25.0)
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(400):
        height = rng.uniform(2.0, 10.0)  # high enough for the whole disc to fit
        ahead, left = rng.uniform(-0.8, 0.8) * height * 0.4, rng.uniform(-0.8, 0.8) * height * 0.7
        window = tilt_window(view, ahead, left, height, radius, math.radians(2.0), tilt_max)
        if window.pitch is None or window.roll is None:
            continue  # the pad already near the edge level: no window
        for pitch in np.linspace(*window.pitch, 4):
            for roll in np.linspace(*window.roll, 4):
                if math.hypot(pitch, roll) <= tilt_max:
                    assert _disc_in_image(camera, (ahead, left), height, roll, pitch, radius), (height, ahead, left, pitch, roll)
                    checked += 1
        # ...and a tilt well beyond it loses the disc.
        assert not _disc_in_image(camera, (ahead, left), height, 0.0, window.pitch[1] + math.radians(8.0), radius)
    assert checked > 1000


def test_the_window_never_holds_back_the_tilt_the_wind_needs_and_the_nose_turns_across_it(settings):
    camera = settings.camera("sim")
    tilt_max = math.radians(25.0)
    keeper = ViewKeeper(CameraView.of(camera), tilt_max, settings.pad.disc_radius, math.radians(3.0), 2.0, math.radians(5.0), math.radians(30.0))
    position = np.array([0.0, 0.0, 1.0])  # right over the pad, 1 m up: the disc fills the view's narrow axis
    t, yaw = 0.0, 0.0
    # Holding against a wind from +x: a steady 20° pitch toward +x (far beyond the narrow axis' window at 1 m).
    for _ in range(300):
        limited = keeper.limit(t, Move(0.0, 0.8, 0.0, 0.0), position, yaw)
        t += 1 / 30
    assert limited.pitch > 0.75  # the steady tilt passes: holding against the wind comes first
    transient = keeper.limit(t, Move(0.0, -0.9, 0.0, 0.0), position, yaw)
    assert transient.pitch > -0.9  # a swing the other way is held back
    # The nose turns (at most 30°/s) until the tilt lies across it, along the image's wide axis.
    targets = []
    for _ in range(150):
        targets.append(keeper.yaw(t, yaw))
        t += 1 / 30
    steps = np.abs(np.diff(targets))
    assert max(steps) <= math.radians(30.0) / 30 + 1e-9
    assert abs(abs(targets[-1]) - math.pi / 2) < 1e-6


def test_searching_the_body_goes_upwind_so_the_tilted_camera_looks_where_asked(settings):
    keeper = ViewKeeper(CameraView.of(settings.camera("sim")), math.radians(25.0), settings.pad.disc_radius, math.radians(3.0), 2.0, math.radians(5.0), math.radians(30.0))
    t = 0.0
    for _ in range(600):  # a steady 20° tilt toward +y: the wind blows toward −y
        keeper.record(t, Move(-0.8, 0.0, 0.0, 0.0), 0.0)
        t += 1 / 30
    offset = keeper.look_offset(5.0)
    assert offset[0] == pytest.approx(0.0, abs=1e-9) and abs(offset[1] - 5.0 * math.tan(0.8 * math.radians(25.0))) < 1e-3


def test_a_pad_out_of_view_for_long_no_longer_bounds_the_tilt(settings):
    """Once the pad has been out of view longer than view_keep_max_age_s there is nothing left to keep in view:
    the tilt toward where the pad should be is flown in full (a bounded chase lost a ship at 10 m)."""
    from daemon.control.guidance import Guidance
    from daemon.control.pid import PositionController, Setpoint
    from daemon.flight.autoland import LandingFlight, LandingPlan
    from daemon.flight.log import TransitionLog
    from estimation.fused import EstimateSource, FusedEstimate

    def pitch(vision_age_s):
        flight = LandingFlight(settings, TransitionLog())
        flight.start("autonomous")
        # 1 m over the pad's edge, the set-point 4 m ahead: the full command tilts far past the view's window.
        source = EstimateSource.VISION if vision_age_s < 0.5 else EstimateSource.DEAD_RECKONING
        estimate = FusedEstimate(0.0, np.array([-0.3, 0.0, 1.0]), np.zeros(3), 0.0, np.eye(7) * 1e-4, source, vision_age_s)
        setpoint = Setpoint(np.array([3.7, 0.0, 1.0]), 0.0, (0.0, 0.0, 0.0))
        move, _, _ = flight.fly(0.0, LandingPlan(Guidance.to(setpoint), estimate, setpoint), PositionController(settings.control))
        return move.pitch

    unbounded = pitch(settings.landing.view_keep_max_age_s + 0.1)
    bounded = pitch(0.05)
    assert unbounded > bounded + 0.1, (unbounded, bounded)
