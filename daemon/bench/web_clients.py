"""Console clients for the web benchmark and tests: ones that stall like a bad network, one that watches.

A stalled reader lets the server's socket buffers fill; from then on every
send to it blocks. The console must drop it without the event loop (and so
the control loop sharing it) noticing.
"""

from __future__ import annotations

import asyncio
import base64
import os
import socket
import time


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


async def count_mjpeg_frames(port: int, seconds: float) -> int:
    """A healthy viewer on a plain socket (an HTTP client library's set-up would itself block the loop)."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    writer.write(f"GET /api/video.mjpeg HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
    frames, tail, end = 0, b"", time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            async with asyncio.timeout(3):
                chunk = await reader.read(65536)
            if not chunk:
                break
            frames += (tail + chunk).count(b"--helideck-frame")
            tail = chunk[-20:]
    finally:
        writer.close()
    return frames


class TickTimes:
    """Wraps a daemon rate meter to keep every tick's time (the meter still counts)."""

    def __init__(self, meter) -> None:  # noqa: ANN001 - daemon.runtime.RateMeter
        self.times: list[float] = []
        original = meter.tick

        def tick(t: float) -> None:
            self.times.append(time.perf_counter())
            original(t)

        meter.tick = tick

    def delays_ms(self, start: float, end: float, period_s: float) -> list[float]:
        """How much later than one period after its predecessor each tick in [start, end) came, sorted."""
        times = [t for t in self.times if start <= t < end]
        return sorted(max(0.0, (b - a) - period_s) * 1e3 for a, b in zip(times, times[1:]))


def p99(values: list[float]) -> float:
    return values[int(0.99 * (len(values) - 1))] if values else float("nan")
