"""Synthetic trajectories for the estimator tests: truth, noisy navdata, delayed vision."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimation.fused import InertialSample, VisionFix


@dataclass
class Truth:
    t: float
    position: np.ndarray  # body in pad frame
    velocity: np.ndarray  # body relative to pad, pad frame
    yaw: float
    heave: float
    heave_rate: float


def circle_flight(t: float, radius: float = 1.0, period: float = 8.0, z0: float = 2.0, heave_amp: float = 0.15, heave_period: float = 7.0, yaw_rate: float = 0.2) -> Truth:
    """A drone circling above a heaving deck (world altitude steady, so the height above the pad oscillates)."""
    w = 2 * math.pi / period
    wh = 2 * math.pi / heave_period
    heave = heave_amp * math.sin(wh * t)
    heave_rate = heave_amp * wh * math.cos(wh * t)
    position = np.array([radius * math.cos(w * t), radius * math.sin(w * t), z0 - heave])
    velocity = np.array([-radius * w * math.sin(w * t), radius * w * math.cos(w * t), -heave_rate])
    yaw = math.remainder(yaw_rate * t, 2 * math.pi)
    return Truth(t, position, velocity, yaw, heave, heave_rate)


def navdata_from(truth: Truth, rng: np.random.Generator, yaw_offset: float = 1.0, velocity_std: float = 0.05, bias=(0.0, 0.0)) -> InertialSample:
    """What the drone would report: body-frame velocity (world vertical), own-reference yaw, ultrasound to the deck."""
    c, s = math.cos(truth.yaw), math.sin(truth.yaw)
    vx, vy = truth.velocity[0] + bias[0], truth.velocity[1] + bias[1]
    body = np.array([c * vx + s * vy, -s * vx + c * vy, truth.velocity[2] + truth.heave_rate])
    body = body + rng.normal(0, velocity_std, 3)
    yaw = math.remainder(truth.yaw + yaw_offset + rng.normal(0, 0.002), 2 * math.pi)
    return InertialSample(truth.t, 0.0, 0.0, yaw, body, altitude=float(truth.position[2] + rng.normal(0, 0.01)))


def vision_from(truth: Truth, rng: np.random.Generator, std: float = 0.02, yaw_std: float = 0.01) -> VisionFix:
    cov = np.diag([std**2, std**2, std**2, yaw_std**2])
    position = truth.position + rng.normal(0, std, 3)
    return VisionFix(truth.t, position, math.remainder(truth.yaw + rng.normal(0, yaw_std), 2 * math.pi), cov)
