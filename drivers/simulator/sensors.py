"""What the drone's own sensors make of the true state: the numbers navdata reports.

The AR.Drone estimates attitude from its IMU (small noise, a per-run
roll/pitch bias until FTRIM, slowly drifting yaw), horizontal velocity from
the bottom camera's optical flow (relative to the surface below — the
moving deck or the sea — with a per-run bias and noise), and altitude from
its ultrasound range to whatever is below, falling back to the barometer
beyond its range. Every tick draws the same number of random numbers from
its own generator, so navdata is reproducible from the seed and does not
depend on whether anyone renders video.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drivers.simulator.physics import GRAVITY, DroneState, Surface
from drivers.simulator.settings import SimSensors
from estimation.frames import rot_z, wrap_angle

_DEG = math.pi / 180.0


@dataclass(frozen=True, slots=True)
class Readings:
    """One tick of sensor output, FLU and SI (the navdata builder converts to the drone's units)."""

    roll: float
    pitch: float
    yaw: float
    vx: float  # heading frame, relative to the surface below
    vy: float
    vz: float
    altitude: float
    ultrasound_deaf: bool
    accel_mg: tuple[float, float, float]  # FLU specific force in milli-g
    gyro_deg_s: tuple[float, float, float]  # FLU body rates


class Sensors:
    """Stateful sensor models (biases, drifts); :meth:`step` once per physics tick."""

    DRAWS_PER_TICK = 13

    def __init__(self, spec: SimSensors, rng: np.random.Generator, rest_height: float = 0.0) -> None:
        self.spec = spec
        self.rest_height = rest_height  # the ultrasound reads 0 standing on the ground
        self.rng = rng
        self.attitude_bias = rng.normal(0.0, spec.attitude_bias_deg * _DEG, 2)
        self.velocity_bias = rng.normal(0.0, spec.velocity_bias, 2)
        self.accel_bias = rng.normal(0.0, spec.accel_bias_mg, 3)
        self.yaw_drift = 0.0
        self.baro_reference: float | None = None
        self.readings: Readings | None = None

    def ftrim(self) -> None:
        """Flat trim on the ground: the roll/pitch bias is calibrated away."""
        self.attitude_bias = np.zeros(2)

    def step(self, state: DroneState, surface: Surface, deck_z: float, dt: float) -> Readings:
        s = self.spec
        n = self.rng.standard_normal(self.DRAWS_PER_TICK)
        self.yaw_drift += s.yaw_drift_deg_per_min * _DEG / math.sqrt(60.0) * math.sqrt(dt) * n[0]
        roll = state.roll + self.attitude_bias[0] + s.attitude_noise_deg * _DEG * n[1]
        pitch = state.pitch + self.attitude_bias[1] + s.attitude_noise_deg * _DEG * n[2]
        yaw = wrap_angle(state.yaw + self.yaw_drift + s.attitude_noise_deg * _DEG * n[3])
        relative = state.velocity - surface.velocity
        v_heading = rot_z(state.yaw)[:2, :2].T @ relative[:2]
        # Optical flow gets worse with height: the surface texture it tracks shrinks in the image.
        flow_noise = s.velocity_noise * (1.0 + s.velocity_noise_growth * max(0.0, surface.height - 1.0))
        vx = v_heading[0] + self.velocity_bias[0] + flow_noise * n[4]
        vy = v_heading[1] + self.velocity_bias[1] + flow_noise * n[5]
        vz = float(state.velocity[2]) + s.velocity_noise * n[6]
        if self.baro_reference is None or not state.flying:
            self.baro_reference = deck_z  # the barometer is zeroed where it stands
        deaf = surface.height > s.ultrasound_max_range
        if deaf:
            altitude = float(state.position[2]) - self.baro_reference + s.baro_noise * n[7]
        else:
            echo_noise = s.altitude_noise if surface.kind == "deck" else s.sea_altitude_noise  # waves scatter the echo
            altitude = max(0.0, surface.height - self.rest_height + echo_noise * n[7])
        # Specific force (what an accelerometer measures), in the body frame.
        specific = state.rotation.T @ (state.acceleration + np.array([0.0, 0.0, GRAVITY]))
        accel = specific / GRAVITY * 1000.0 + self.accel_bias + s.accel_noise_mg * n[8:11]
        gyro = np.degrees(state.angular_rates) + s.gyro_noise_deg_s * np.array([n[11], n[12], 0.5 * (n[11] - n[12])])
        self.readings = Readings(roll, pitch, yaw, float(vx), float(vy), vz, altitude, deaf, tuple(accel), tuple(gyro))
        return self.readings
