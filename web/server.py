"""Run the console inside the daemon's own event loop, and stop it cleanly on cancellation.

No second loop and no thread: uvicorn's ``Server.serve()`` is awaited as one
more coroutine beside the control loop. The daemon owns the process'
signals, so uvicorn's signal capture is switched off.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import Callable, Iterator

import uvicorn
from fastapi import FastAPI

from daemon.errors import ConfigError

SHUTDOWN_GRACE_S = 2.0
MAX_WS_MESSAGE_BYTES = 64 * 1024  # a velocity command is ~100 bytes
MAX_HEADER_BYTES = 32 * 1024


class _EmbeddedServer(uvicorn.Server):
    @contextlib.contextmanager
    def capture_signals(self) -> Iterator[None]:
        yield


def bind_socket(host: str, port: int) -> socket.socket:
    """Bind first, so port 0 yields a known free port and a taken port is a clear error."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    # Accepted sockets inherit this: no Nagle, so a response's header and body writes do not wait
    # ~40 ms for the client's delayed ACK (every REST call paid that otherwise).
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    try:
        sock.bind((host.strip("[]"), port))
    except OSError as error:
        sock.close()
        raise ConfigError(f"web: cannot listen on {host}:{port}: {error.strerror or error}") from None
    sock.listen(128)
    sock.setblocking(False)
    return sock


async def serve(
    app: FastAPI,
    host: str,
    port: int,
    *,
    sock: socket.socket | None = None,
    on_listening: Callable[[int], None] | None = None,
    log_level: str = "warning",
) -> None:
    """Serve ``app`` until cancelled; ``on_listening(port)`` fires once the socket is bound.

    On cancellation every live stream is ended, connections get
    ``SHUTDOWN_GRACE_S`` to finish, then the CancelledError propagates.
    """
    sock = sock if sock is not None else bind_socket(host, port)
    bound_port = sock.getsockname()[1]
    # No per-message deflate: telemetry is ~2 KB of JSON; compressing it costs loop time, saves nothing on loopback or Wi-Fi.
    config = uvicorn.Config(
        app, lifespan="off", log_level=log_level, access_log=False, timeout_graceful_shutdown=SHUTDOWN_GRACE_S,
        ws_ping_interval=10.0, ws_ping_timeout=10.0, ws_max_size=MAX_WS_MESSAGE_BYTES, ws_per_message_deflate=False, h11_max_incomplete_event_size=MAX_HEADER_BYTES,
    )
    server = _EmbeddedServer(config)
    console = getattr(app.state, "console", None)
    inner = asyncio.create_task(server.serve(sockets=[sock]), name="web-uvicorn")
    if on_listening is not None:
        on_listening(bound_port)
    try:
        await asyncio.shield(inner)
    except asyncio.CancelledError:
        server.should_exit = True
        if console is not None:
            await console.close()
        done, _ = await asyncio.wait({inner}, timeout=SHUTDOWN_GRACE_S + 1.0)
        if not done:
            server.force_exit = True
            inner.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await inner
        raise
    finally:
        if console is not None:
            await console.close()
        sock.close()
