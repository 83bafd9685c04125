"""The thesis' sequential landing planner, exactly as §4.6 describes it.

From the current position it publishes intermediate set-points at 10 Hz that
move at 0.4 m/s toward each main waypoint — (0, 0, 2) then (0, 0, 0.3) — with
the speed reduced in proportion to the distance left once the intermediate
set-point is within 1 m of the waypoint. When the drone is within 0.01 m of
the current waypoint the next one is chosen; after the last, it lands. Yaw
set-point zero throughout. It never decides whether landing is safe: that is
why the thesis calls it *automated*, and why :mod:`daemon.control.landing` exists.
"""

from __future__ import annotations

import math

import numpy as np

from daemon.control.guidance import Guidance, Transition
from daemon.control.pid import Setpoint
from daemon.control.settings import PlannerSettings
from estimation.fused import FusedEstimate


class ThesisPlanner:
    name = "thesis"

    def __init__(self, settings: PlannerSettings) -> None:
        self.settings = settings
        self.transitions: list[Transition] = []
        self._setpoint: np.ndarray | None = None
        self._velocity = np.zeros(3)
        self._waypoint_index = 0
        self._next_publish = -math.inf
        self._done = False
        self.state = "IDLE"

    @property
    def waypoint_index(self) -> int:
        return self._waypoint_index

    @property
    def finished(self) -> bool:
        return self._done

    def _enter(self, t: float, state: str, reason: str) -> None:
        self.transitions.append(Transition(t, self.state, state, reason))
        self.state = state

    def start(self, t: float, estimate: FusedEstimate) -> None:
        self._setpoint = np.asarray(estimate.position, dtype=float).copy()
        self._waypoint_index = 0
        self._next_publish = t
        self._done = False
        self._enter(t, "WAYPOINT_1", "automated landing started")

    def step(self, t: float, estimate: FusedEstimate | None) -> Guidance:
        s = self.settings
        if self._done:
            return Guidance.land()
        if self._setpoint is None:
            if estimate is None:
                return Guidance.hover()
            self.start(t, estimate)
        assert self._setpoint is not None
        waypoint = np.array(s.waypoints[self._waypoint_index], dtype=float)
        if estimate is not None and float(np.linalg.norm(np.asarray(estimate.position) - waypoint)) < s.reached_tolerance:
            if self._waypoint_index + 1 >= len(s.waypoints):
                self._done = True
                self._enter(t, "LAND", f"within {s.reached_tolerance} m of the last waypoint")
                return Guidance.land()
            self._waypoint_index += 1
            self._enter(t, f"WAYPOINT_{self._waypoint_index + 1}", f"within {s.reached_tolerance} m of waypoint {self._waypoint_index}")
            waypoint = np.array(s.waypoints[self._waypoint_index], dtype=float)
        if t >= self._next_publish:
            period = 1.0 / s.rate_hz
            self._next_publish = max(self._next_publish + period, t)
            offset = waypoint - self._setpoint
            distance = float(np.linalg.norm(offset))
            speed = s.speed if distance >= s.slowdown_radius else max(s.speed * distance / s.slowdown_radius, s.min_speed)
            step = min(distance, speed * period)
            direction = offset / distance if distance > 0.0 else np.zeros(3)
            self._setpoint = self._setpoint + direction * step
            self._velocity = direction * (step / period)
        x, y, z = (float(v) for v in self._setpoint)
        return Guidance.to(Setpoint((x, y, z), 0.0, tuple(float(v) for v in self._velocity)))
