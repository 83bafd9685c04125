"""A reference beat in the test's own event loop: what the loop itself managed while a part was measured.

On a loaded machine the event loop is late by however long the process
waited for a core; no coroutine can beat that. A timing claim about a part
that shares the loop ("the keep-alive keeps its rate", "link loss is seen
within one check") is therefore stated against a :class:`Metronome`
running beside it: a plain ``await asyncio.sleep(period)`` loop recording
when it woke. Its count is the number of ticks a naive timer achieved, its
longest gap minus the period is the loop's worst stall in the window; the
absolute figures on an idle machine are the benchmarks' job.

Each beat also reads the loop thread's scheduler accounting (Linux
``/proc/thread-self/schedstat``: time run, time spent runnable but waiting
for a core). Of a late beat's delay, the part not spent waiting for a core
is the loop's own doing (a callback running long, a call that blocked):
:attr:`own_stall_s` is a lower bound on it that other processes' load can
only lower, never raise, so "the loop never held itself up for long" can be
asserted on any machine.

With ``whole_process=True`` a beat also sums the run-queue waits of all the
process's threads (``/proc/self/task/*/schedstat``). A thread preempted
while it holds the GIL (the H.264 decoder's, a thread-pool call) keeps the
loop waiting on the GIL, not for a core: the loop thread's own accounting
counts that as the loop's doing. Of a gap, the larger of the two waits is
taken as load, so the own stall stays a lower bound on what the loop did
itself.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from pathlib import Path

SCHEDSTAT = Path("/proc/thread-self/schedstat")
PROCESS_TASKS = Path("/proc/self/task")


def _runqueue_wait_s(path: Path = SCHEDSTAT) -> float:
    """Seconds this thread (or the thread of ``path``) has spent runnable but not running (0 where the kernel does not say)."""
    try:
        return int(path.read_text().split()[1]) * 1e-9
    except (OSError, IndexError, ValueError):
        return 0.0


def _process_runqueue_wait_s() -> float:
    """Seconds all of this process's live threads have spent runnable but not running, summed."""
    return sum(_runqueue_wait_s(path) for path in PROCESS_TASKS.glob("*/schedstat"))


class Metronome:
    """``async with Metronome(0.01) as beat:`` … then ``beat.ticks_between(a, b)``, ``beat.stall_s``, ``beat.own_stall_s``."""

    def __init__(self, period_s: float, whole_process: bool = False) -> None:
        self.period_s = period_s
        self.whole_process = whole_process
        self.wakes: list[float] = []  # time.perf_counter() of every wake-up (CLOCK_MONOTONIC, as loop.time() and time.monotonic())
        self.waits: list[float] = []  # the loop thread's run-queue wait at each wake-up, s
        self.process_waits: list[float] = []  # with whole_process: all the process's threads' run-queue waits, summed, s
        self._task: asyncio.Task | None = None

    def _mark(self) -> None:
        self.wakes.append(time.perf_counter())
        self.waits.append(_runqueue_wait_s())
        if self.whole_process:
            self.process_waits.append(_process_runqueue_wait_s())

    async def __aenter__(self) -> "Metronome":
        async def beat() -> None:
            while True:
                await asyncio.sleep(self.period_s)
                self._mark()

        self._mark()
        self._task = asyncio.create_task(beat())
        return self

    async def __aexit__(self, *exc: object) -> None:
        assert self._task is not None
        self._task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await self._task

    def _process_wait(self, i: int) -> float:
        """The process's threads' run-queue wait between beats ``i`` and ``i + 1`` (0 unless whole_process; a thread
        that ended in between takes its count with it, so the loop thread's own wait is the floor)."""
        return self.process_waits[i + 1] - self.process_waits[i] if self.whole_process else 0.0

    def ticks_between(self, start: float, end: float) -> int:
        return sum(1 for t in self.wakes if start <= t <= end)

    def _gaps(self, start: float, end: float) -> list[tuple[float, float]]:
        """(wall gap, run-queue wait in it) of the gaps that overlap ``start`` .. ``end``."""
        return [
            (self.wakes[i + 1] - self.wakes[i], max(self.waits[i + 1] - self.waits[i], self._process_wait(i)))
            for i in range(len(self.wakes) - 1)
            if self.wakes[i + 1] >= start and self.wakes[i] <= end
        ]

    @property
    def stall_s(self) -> float:
        """The longest the loop kept this beat waiting beyond its period (0 on an idle machine, give or take a ms)."""
        return self.stall_between(float("-inf"), float("inf"))

    def stall_between(self, start: float, end: float) -> float:
        """As :attr:`stall_s`, over the gaps that overlap ``start`` .. ``end``."""
        return max((max(0.0, wall - self.period_s) for wall, _ in self._gaps(start, end)), default=0.0)

    @property
    def own_stall_s(self) -> float:
        """The longest beat delay not spent waiting for a core: the loop's own stall, as a lower bound."""
        return self.own_stall_between(float("-inf"), float("inf"))

    def own_stall_between(self, start: float, end: float) -> float:
        return max((max(0.0, wall - waited - self.period_s) for wall, waited in self._gaps(start, end)), default=0.0)
