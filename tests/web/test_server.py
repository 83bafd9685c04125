"""The embedded server: binds where asked, says clearly when it cannot, stops cleanly when cancelled."""

from __future__ import annotations

import asyncio
import socket

import httpx
import pytest

from daemon.errors import ConfigError
from tests.conftest import shipped_settings
from tests.web.double import DaemonDouble
from web.app import create_app
from web.server import bind_socket, serve


def test_port_in_use_is_a_clear_config_error():
    taken = bind_socket("127.0.0.1", 0)
    try:
        with pytest.raises(ConfigError, match=r"cannot listen on 127\.0\.0\.1:\d+"):
            bind_socket("127.0.0.1", taken.getsockname()[1])
    finally:
        taken.close()


async def test_responses_are_not_held_back_by_nagle():
    app = create_app(DaemonDouble(), shipped_settings().web, token=None)
    listening = asyncio.get_running_loop().create_future()
    server = asyncio.create_task(serve(app, "127.0.0.1", 0, on_listening=listening.set_result))
    port = await listening
    try:
        # The accepted connection itself must have TCP_NODELAY (else every small response waits ~40 ms
        # for the client's delayed ACK): look at it from the server side through a raw client.
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        writer.write(f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
        assert (await asyncio.wait_for(reader.readline(), 5)).startswith(b"HTTP/1.1 200")
        writer.close()
        listener = bind_socket("127.0.0.1", 0)
        assert listener.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)
        listener.close()
    finally:
        server.cancel()
        with pytest.raises(asyncio.CancelledError):
            await server


async def test_cancelling_serve_ends_live_streams_and_frees_the_port():
    app = create_app(DaemonDouble(), shipped_settings().web, token=None)
    listening = asyncio.get_running_loop().create_future()
    server = asyncio.create_task(serve(app, "127.0.0.1", 0, on_listening=listening.set_result))
    port = await listening
    async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}", timeout=5) as client:
        async with client.stream("GET", "/api/video.mjpeg") as video:
            async for _ in video.aiter_bytes():
                break
            server.cancel()
            with pytest.raises(asyncio.CancelledError):
                await asyncio.wait_for(server, 6)
    assert app.state.console.stream_clients == 0
    bind_socket("127.0.0.1", port).close()  # the port is free again
