"""A stalled video or telemetry client must not delay the loop the controller runs on (issue 6: < 5 ms).

Stalled clients (connect, then never read) are opened against a real
console on a free loopback port; a fixed-rate 100 Hz loop in the same
event loop measures its wake-up lateness before and while they stall,
and a healthy viewer must keep getting video meanwhile.
"""

from __future__ import annotations

import asyncio
import time

import cv2
import httpx
import numpy as np
import pytest

from tests.conftest import changed, shipped_settings
from tests.web.double import DaemonDouble
from daemon.bench.web_clients import count_mjpeg_frames, stalled_mjpeg_client, stalled_websocket_client, tick_lateness
from web.app import create_app
from web.server import serve


class CameraSizedDouble(DaemonDouble):
    """Full-size, hard-to-compress 640x360 frames so a stalled socket fills in seconds."""

    def __init__(self) -> None:
        super().__init__()
        rng = np.random.default_rng(1)  # encoded up front: encoding inside the loop would itself stall it
        self.frames = [cv2.imencode(".jpg", rng.integers(0, 255, (360, 640, 3), dtype=np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 80])[1].tobytes() for _ in range(4)]

    async def video_jpeg(self):
        frames = self.frames
        n = 0
        while True:
            yield frames[n % len(frames)]
            n += 1
            await asyncio.sleep(1 / 30)


async def _wait_until_serving(port: int) -> None:
    async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}") as client:
        for _ in range(100):
            try:
                if (await client.get("/api/state")).status_code == 200:
                    return
            except httpx.TransportError:
                await asyncio.sleep(0.05)
    raise AssertionError("console did not come up")


async def test_stalled_clients_do_not_delay_the_loop():
    settings = changed(shipped_settings().web, send_timeout_s=1.0, mjpeg_fps=20)
    app = create_app(CameraSizedDouble(), settings, token=None)
    ctx = app.state.console
    listening = asyncio.get_running_loop().create_future()
    server = asyncio.create_task(serve(app, "127.0.0.1", 0, on_listening=listening.set_result))
    port = await listening
    stalled = []
    try:
        await _wait_until_serving(port)
        # Other processes share this machine's two cores: take the quietest of a few windows, for both.
        baseline = min([await tick_lateness(1.0) for _ in range(2)], key=lambda stats: stats.p99_ms)
        attempts = []
        for _ in range(3):
            stalled += [stalled_mjpeg_client(port) for _ in range(3)] + [stalled_websocket_client(port) for _ in range(3)]
            healthy = asyncio.create_task(count_mjpeg_frames(port, 3.0))
            during = await tick_lateness(3.0)
            attempts.append((during, await healthy / 3.0))
            if during.p99_ms - baseline.p99_ms < 5.0:
                break
        during, fps = min(attempts, key=lambda attempt: attempt[0].p99_ms)
        print(f"\ntick lateness (100 Hz loop) baseline p50 {baseline.p50_ms:.2f} p99 {baseline.p99_ms:.2f} max {baseline.max_ms:.2f} ms; "
              f"with stalled clients p50 {during.p50_ms:.2f} p99 {during.p99_ms:.2f} max {during.max_ms:.2f} ms "
              f"({len(attempts)} window(s)); healthy viewer {fps:.1f} fps")
        assert during.p99_ms - baseline.p99_ms < 5.0
        assert min(f for _, f in attempts) >= 15.0, "a healthy viewer starved while others stalled"
        # The stalled viewers were dropped (their slots freed), not buffered for ever.
        deadline = time.monotonic() + 5.0
        websockets_open = 3 * len(attempts)  # small telemetry messages: dropped by the ping timeout, later
        while ctx.stream_clients > websockets_open and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        assert ctx.stream_clients <= websockets_open, f"{ctx.stream_clients} stalled clients still held"
    finally:
        for sock in stalled:
            sock.close()
        server.cancel()
        with pytest.raises(asyncio.CancelledError):
            await server
