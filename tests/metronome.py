"""A reference beat in the test's own event loop: what the loop itself managed while a part was measured.

On a loaded machine the event loop is late by however long the process
waited for a core; no coroutine can beat that. A timing claim about a part
that shares the loop ("the keep-alive keeps its rate", "link loss is seen
within one check") is therefore stated against a :class:`Metronome`
running beside it: a plain ``await asyncio.sleep(period)`` loop recording
when it woke. Its count is the number of ticks a naive timer achieved, its
longest gap minus the period is the loop's worst stall in the window; the
absolute figures on an idle machine are the benchmarks' job.
"""

from __future__ import annotations

import asyncio
import contextlib
import time


class Metronome:
    """``async with Metronome(0.01) as beat:`` … then ``beat.ticks_between(a, b)``, ``beat.stall_s``."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.wakes: list[float] = []  # time.perf_counter() of every wake-up (CLOCK_MONOTONIC, as loop.time() and time.monotonic())
        self._task: asyncio.Task | None = None

    async def __aenter__(self) -> "Metronome":
        async def beat() -> None:
            while True:
                await asyncio.sleep(self.period_s)
                self.wakes.append(time.perf_counter())

        self.wakes.append(time.perf_counter())
        self._task = asyncio.create_task(beat())
        return self

    async def __aexit__(self, *exc: object) -> None:
        assert self._task is not None
        self._task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await self._task

    def ticks_between(self, start: float, end: float) -> int:
        return sum(1 for t in self.wakes if start <= t <= end)

    @property
    def stall_s(self) -> float:
        """The longest the loop kept this beat waiting beyond its period (0 on an idle machine, give or take a ms)."""
        return self.stall_between(float("-inf"), float("inf"))

    def stall_between(self, start: float, end: float) -> float:
        """As :attr:`stall_s`, over the gaps that overlap ``start`` .. ``end``."""
        gaps = [b - a for a, b in zip(self.wakes, self.wakes[1:]) if b >= start and a <= end]
        return max(0.0, max(gaps, default=0.0) - self.period_s)
