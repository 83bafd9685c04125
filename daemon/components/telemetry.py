"""The telemetry publisher: a snapshot at ``[daemon] snapshot_hz`` into a latest-value broadcast.

An absolute schedule, so the rate does not sag by the work per snapshot;
readers of unknown speed skip to the newest snapshot, none ever queues.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable

from daemon.broadcast import Latest
from daemon.components.rates import RateMeter
from daemon.interface import StateSnapshot


class TelemetryPublisher:
    def __init__(self, snapshot_hz: float, snapshot: Callable[[], StateSnapshot], meter: RateMeter, now: Callable[[], float]) -> None:
        self._period = 1.0 / snapshot_hz
        self._snapshot = snapshot
        self._meter = meter
        self._now = now
        self._latest: Latest[StateSnapshot] = Latest()

    async def run(self) -> None:
        next_t = self._now()
        while True:
            self._meter.tick(self._now())
            self._latest.publish(self._snapshot())
            next_t += self._period
            delay = next_t - self._now()
            if delay < -self._period:
                next_t, delay = self._now(), 0.0
            await asyncio.sleep(max(delay, 0.0))

    async def updates(self) -> AsyncIterator[StateSnapshot]:
        async for snapshot in self._latest.updates():
            yield snapshot

    def close(self) -> None:
        self._latest.close()
