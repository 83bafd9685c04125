"""Sliding windows over the streams: events per second for the console, samples for the preflight."""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

RATE_NAMES: tuple[str, ...] = ("navdata", "video", "vision", "control", "telemetry")


def rate_over_window(times: Iterable[float], now: float, window_s: float) -> float:
    """Events per second: those in the ``window_s`` ending at ``now``, over the window's length.

    Never the inverse of one interval: two events a microsecond apart are
    two events in the window, not a million per second. A stream that began
    less than a window ago reads low until the window has filled.
    """
    return sum(1 for t in times if now - window_s < t <= now) / window_s


class RateMeter:
    """Events per second over a sliding window (for the console's figures)."""

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self._times: deque[float] = deque()

    def tick(self, t: float) -> None:
        self._times.append(t)
        self._trim(t)

    def rate(self, now: float) -> float:
        self._trim(now)
        return rate_over_window(self._times, now, self.window_s)

    def _trim(self, now: float) -> None:
        while self._times and now - self._times[0] >= self.window_s:
            self._times.popleft()


def rate_meters() -> dict[str, RateMeter]:
    """One meter per stream the daemon runs, keyed by :data:`RATE_NAMES`."""
    return {name: RateMeter() for name in RATE_NAMES}


class SampleWindow:
    """Time-stamped samples over the last ``window_s`` (navdata sequence numbers, fixes per frame): the preflight's evidence."""

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._samples: deque[tuple[float, float]] = deque()

    def add(self, t: float, value: float) -> None:
        self._samples.append((t, value))
        self._trim(t)

    def samples(self, now: float) -> list[tuple[float, float]]:
        """``(t, value)`` pairs inside the window ending at ``now``, oldest first."""
        self._trim(now)
        return list(self._samples)

    def _trim(self, now: float) -> None:
        while self._samples and now - self._samples[0][0] > self.window_s:
            self._samples.popleft()
