"""Latest-value fan-out from the daemon to any number of browsers, with back-pressure.

One producer per stream reads the daemon (and serialises once); each client
waits for a value newer than the one it last sent. A slow or stalled client
therefore only ever skips values: nothing queues up, nothing waits on it
except its own coroutine, and a client that cannot take one message within
``send_timeout_s`` is dropped. Producers run only while someone watches.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Generic, TypeVar

log = logging.getLogger(__name__)

T = TypeVar("T")

SOURCE_RETRY_S = 0.5  # after the daemon's stream fails, try again this soon


class StreamClosed(Exception):
    """The console is shutting down; every stream ends."""


class LatestHub(Generic[T]):
    """Keeps the newest value of one daemon stream and wakes whoever waits for it."""

    def __init__(self, name: str, source: Callable[[], AsyncIterator[T]], closing: asyncio.Event) -> None:
        self.name = name
        self._source = source
        self._closing = closing
        self._value: T | None = None
        self._seq = 0
        self._fresh = asyncio.Event()
        self._subscribers = 0
        self._producer: asyncio.Task[None] | None = None
        self.published = 0

    @property
    def subscribers(self) -> int:
        return self._subscribers

    @property
    def latest(self) -> tuple[int, T | None]:
        return self._seq, self._value

    async def _produce(self) -> None:
        while not self._closing.is_set():
            try:
                async for value in self._source():
                    self._publish(value)
                    if self._closing.is_set():
                        return
            except asyncio.CancelledError:
                raise
            except Exception as error:  # the daemon's stream failed: the console stays up and retries
                log.warning("%s stream failed: %s: %s", self.name, type(error).__name__, error)
            await asyncio.sleep(SOURCE_RETRY_S)

    def _publish(self, value: T) -> None:
        self._value = value
        self._seq += 1
        self.published += 1
        fresh, self._fresh = self._fresh, asyncio.Event()
        fresh.set()

    async def _wait_newer(self, seq: int) -> tuple[int, T]:
        while self._seq <= seq or self._value is None:
            if self._closing.is_set():
                raise StreamClosed
            fresh = self._fresh
            closing = asyncio.ensure_future(self._closing.wait())
            waiter = asyncio.ensure_future(fresh.wait())
            try:
                await asyncio.wait({closing, waiter}, return_when=asyncio.FIRST_COMPLETED)
            finally:
                closing.cancel()
                waiter.cancel()
        return self._seq, self._value

    @contextlib.asynccontextmanager
    async def subscription(self) -> AsyncIterator[Callable[[int], Awaitable[tuple[int, T]]]]:
        """``async with hub.subscription() as newer: seq, value = await newer(last_seq)``."""
        self._subscribers += 1
        if self._producer is None or self._producer.done():
            self._producer = asyncio.create_task(self._produce(), name=f"web-{self.name}")
        try:
            yield self._wait_newer
        finally:
            self._subscribers -= 1
            if self._subscribers == 0:
                await self.stop()

    async def stop(self) -> None:
        producer, self._producer = self._producer, None
        if producer is not None and not producer.done():
            producer.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await producer


async def paced(hub: LatestHub[T], max_hz: float) -> AsyncIterator[T]:
    """Newest values of ``hub``, at most ``max_hz`` per second; values in between are skipped."""
    period = 1.0 / max_hz
    seq = 0
    async with hub.subscription() as newer:
        next_time = time.monotonic()
        while True:
            delay = next_time - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            seq, value = await newer(seq)
            next_time = max(next_time + period, time.monotonic())
            yield value


async def poll(read: Callable[[], T], rate_hz: float, closing: asyncio.Event) -> AsyncIterator[T]:
    """Call a cheap, non-blocking reader at a fixed rate (the telemetry source)."""
    period = 1.0 / rate_hz
    next_time = time.monotonic()
    while not closing.is_set():
        yield read()
        next_time += period
        now = time.monotonic()
        if next_time < now:  # we fell behind (a busy loop): do not burst to catch up
            next_time = now
        await asyncio.sleep(next_time - now)
