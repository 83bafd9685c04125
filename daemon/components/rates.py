"""Events per second over a sliding window: the loop and stream rates the console shows."""

from __future__ import annotations

from collections import deque

RATE_NAMES: tuple[str, ...] = ("navdata", "video", "vision", "control", "telemetry")


class RateMeter:
    """Events per second over a sliding window (for the console's figures)."""

    def __init__(self, window_s: float = 2.0) -> None:
        self._window = window_s
        self._times: deque[float] = deque()

    def tick(self, t: float) -> None:
        self._times.append(t)
        while self._times and t - self._times[0] > self._window:
            self._times.popleft()

    def rate(self, now: float) -> float:
        while self._times and now - self._times[0] > self._window:
            self._times.popleft()
        if len(self._times) < 2:
            return 0.0
        return (len(self._times) - 1) / max(self._times[-1] - self._times[0], 1e-6)


def rate_meters() -> dict[str, RateMeter]:
    """One meter per stream the daemon runs, keyed by :data:`RATE_NAMES`."""
    return {name: RateMeter() for name in RATE_NAMES}
