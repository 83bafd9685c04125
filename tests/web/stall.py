"""Helpers to misbehave like a bad network: clients that connect and then never read.

A stalled reader lets the server's socket buffers fill; from then on every
send to it blocks. The console must drop it without the event loop (and so
the control loop sharing it) noticing.
"""

from __future__ import annotations

import asyncio
import base64
import os
import socket
import statistics
import time
from dataclasses import dataclass


def _tiny_buffer_socket(port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # fill up fast
    sock.connect(("127.0.0.1", port))
    return sock


def stalled_mjpeg_client(port: int) -> socket.socket:
    sock = _tiny_buffer_socket(port)
    sock.sendall(f"GET /api/video.mjpeg HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
    return sock  # and never read


def stalled_websocket_client(port: int, path: str = "/api/telemetry") -> socket.socket:
    sock = _tiny_buffer_socket(port)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    return sock


@dataclass
class TickStats:
    ticks: int
    p50_ms: float
    p99_ms: float
    max_ms: float


async def tick_lateness(duration_s: float, period_s: float = 0.01) -> TickStats:
    """Run a fixed-rate loop like the control loop and record how late each tick wakes up."""
    late: list[float] = []
    next_time = time.perf_counter() + period_s
    end = time.perf_counter() + duration_s
    while next_time < end:
        await asyncio.sleep(max(0.0, next_time - time.perf_counter()))
        late.append(max(0.0, time.perf_counter() - next_time))
        next_time += period_s
    late.sort()
    return TickStats(len(late), 1e3 * statistics.median(late), 1e3 * late[int(0.99 * (len(late) - 1))], 1e3 * late[-1])
