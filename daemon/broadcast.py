"""Latest-value broadcast: many readers, each sees the newest value, none ever queues.

Telemetry and video go to consumers of unknown speed (a browser on bad
Wi-Fi, an external controller). A queue per consumer would grow without
bound or make the producer wait; here the producer only replaces one value
and wakes readers, and a slow reader simply skips to the newest.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Generic, TypeVar

T = TypeVar("T")


class Latest(Generic[T]):
    def __init__(self) -> None:
        self._value: T | None = None
        self._version = 0
        self._changed = asyncio.Event()
        self._closed = False

    @property
    def value(self) -> T | None:
        return self._value

    @property
    def version(self) -> int:
        return self._version

    def publish(self, value: T) -> None:
        self._value = value
        self._version += 1
        # Wake everyone waiting on the current event, then arm a fresh one.
        changed, self._changed = self._changed, asyncio.Event()
        changed.set()

    def close(self) -> None:
        """End every reader's iteration (shutdown)."""
        self._closed = True
        changed, self._changed = self._changed, asyncio.Event()
        changed.set()

    async def updates(self) -> AsyncIterator[T]:
        """Yield the current value (if any), then each newer one; skipped values are never replayed."""
        seen = 0
        while not self._closed:
            if self._version != seen and self._value is not None:
                seen = self._version
                yield self._value
                continue
            await self._changed.wait()
