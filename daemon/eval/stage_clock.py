"""Where a lock-step run's time goes: CPU and wall seconds billed to named stages, lap by lap.

A study is hundreds of runs, so the question "what does a run cost, and in
which part" must be answerable with figures (``helideck bench study``).
:class:`StageClock` bills the time since its previous lap to the stage named
by each :meth:`~StageClock.lap`, so one clock read per stage boundary covers
the whole loop with nothing left unaccounted. CPU time is the process's (all
threads: libx264 or OpenCV helpers count too); it measures the run's own
cost however busy the machine is, which wall time does not.
:data:`NO_CLOCK` is what an ordinary run uses: laps that cost nothing.
"""

from __future__ import annotations

import time


class StageClock:
    """CPU and wall seconds, and lap counts, per stage since the clock was made."""

    def __init__(self) -> None:
        self.cpu_s: dict[str, float] = {}
        self.wall_s: dict[str, float] = {}
        self.laps: dict[str, int] = {}
        self._cpu = time.process_time()
        self._wall = time.perf_counter()

    def lap(self, stage: str) -> None:
        """Bill everything since the previous lap to ``stage``."""
        cpu, wall = time.process_time(), time.perf_counter()
        self.cpu_s[stage] = self.cpu_s.get(stage, 0.0) + cpu - self._cpu
        self.wall_s[stage] = self.wall_s.get(stage, 0.0) + wall - self._wall
        self.laps[stage] = self.laps.get(stage, 0) + 1
        self._cpu, self._wall = cpu, wall


class _NoClock(StageClock):
    def __init__(self) -> None:  # noqa: D107 - nothing to keep
        pass

    def lap(self, stage: str) -> None:
        pass


NO_CLOCK: StageClock = _NoClock()
