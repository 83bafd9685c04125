"""What every console route needs: the daemon, the settings, the limiter and the live streams.

Stored on ``app.state.console`` so handlers stay plain functions and a test
can build as many independent apps as it likes.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Iterator
from dataclasses import dataclass, field

from fastapi import Request
from starlette.requests import HTTPConnection

from daemon.interface import FlightDaemonApi
from web.security import RateLimiter
from web.settings import WebSettings
from web.streams import LatestHub, poll


class TooManyViewers(Exception):
    """Every stream slot is taken; a new viewer is refused rather than slowing the others."""


@dataclass
class ConsoleContext:
    daemon: FlightDaemonApi
    settings: WebSettings
    token: str | None
    limiter: RateLimiter = field(init=False)
    closing: asyncio.Event = field(init=False)
    telemetry: LatestHub[str] = field(init=False)
    video: LatestHub[bytes] = field(init=False)
    stream_clients: int = 0

    def __post_init__(self) -> None:
        s = self.settings
        self.limiter = RateLimiter({"command": (s.command_rate_hz, s.command_burst), "external": (s.external_rate_hz, s.external_burst)})
        self.closing = asyncio.Event()
        # Serialise each snapshot once, whatever the number of viewers.
        self.telemetry = LatestHub("telemetry", lambda: poll(lambda: self.daemon.snapshot().model_dump_json(), s.telemetry_hz, self.closing), self.closing)
        self.video = LatestHub("video", lambda: self.daemon.video_jpeg(), self.closing)

    @contextlib.contextmanager
    def stream_slot(self) -> Iterator[None]:
        if self.stream_clients >= self.settings.max_stream_clients:
            raise TooManyViewers(f"all {self.settings.max_stream_clients} stream slots are in use")
        self.stream_clients += 1
        try:
            yield
        finally:
            self.stream_clients -= 1

    async def close(self) -> None:
        """End every stream (the server is shutting down)."""
        self.closing.set()
        await self.telemetry.stop()
        await self.video.stop()


def console(connection: HTTPConnection) -> ConsoleContext:
    return connection.app.state.console


def client_key(request: Request) -> str:
    return request.client.host if request.client else "unknown"
