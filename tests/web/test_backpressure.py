"""A stalled video or telemetry client must not hold up the loop the controller runs on.

Stalled clients (connect, then never read) are opened against a real
console on a free loopback port. A metronome in the same event loop reads
the loop thread's scheduler accounting, so what the loop did to itself (a
send that blocked on a full socket, a callback that ran long) is told
apart from waiting for a core on a busy machine; a healthy viewer must keep
getting what the camera makes meanwhile. The added control-tick delay in
milliseconds (issue 6: < 5 ms) is a benchmark: ``helideck bench web``.
"""

from __future__ import annotations

import asyncio
import time

import cv2
import httpx
import numpy as np
import pytest

from tests.conftest import changed, shipped_settings
from tests.metronome import Metronome
from tests.web.double import DaemonDouble
from daemon.bench.web_clients import count_mjpeg_frames, stalled_mjpeg_client, stalled_websocket_client
from web.app import create_app
from web.server import serve

pytestmark = pytest.mark.realtime


class CameraSizedDouble(DaemonDouble):
    """Full-size, hard-to-compress 640x360 frames so a stalled socket fills in seconds."""

    def __init__(self) -> None:
        super().__init__()
        self.made = 0
        rng = np.random.default_rng(1)  # encoded up front: encoding inside the loop would itself stall it
        self.frames = [cv2.imencode(".jpg", rng.integers(0, 255, (360, 640, 3), dtype=np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 80])[1].tobytes() for _ in range(4)]

    async def video_jpeg(self):
        frames = self.frames
        n = 0
        while True:
            yield frames[n % len(frames)]
            n += 1
            self.made += 1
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


async def test_stalled_clients_do_not_hold_up_the_loop_or_a_healthy_viewer():
    settings = changed(shipped_settings().web, send_timeout_s=1.0, mjpeg_fps=20)
    camera = CameraSizedDouble()
    app = create_app(camera, settings, token=None)
    ctx = app.state.console
    listening = asyncio.get_running_loop().create_future()
    server = asyncio.create_task(serve(app, "127.0.0.1", 0, on_listening=listening.set_result))
    port = await listening
    stalled = []
    window_s = 3.0
    try:
        await _wait_until_serving(port)
        async with Metronome(0.005, whole_process=True) as beat:  # the console's worker threads share the GIL
            stalled += [stalled_mjpeg_client(port) for _ in range(3)] + [stalled_websocket_client(port) for _ in range(3)]
            made = camera.made
            frames = await count_mjpeg_frames(port, window_s)
            made = camera.made - made
        print(f"\nwith 6 stalled clients: loop late by up to {beat.stall_s * 1000:.0f} ms, {beat.own_stall_s * 1000:.0f} ms of it its own doing; "
              f"healthy viewer {frames} frames of {made} made in {window_s:g} s")
        # A send that blocked on a full socket would hold the loop for send_timeout_s (1 s); 100 ms of the
        # loop's own stall (waiting for a core excluded) leaves room for a busy machine's slower callbacks.
        assert beat.own_stall_s < 0.1, f"the loop held itself up for {beat.own_stall_s * 1000:.0f} ms"
        # The healthy viewer gets what the camera made (capped at mjpeg_fps), less the frames in flight at
        # either end of the window: the stalled ones took nothing from it.
        assert frames >= 0.8 * min(made, settings.mjpeg_fps * window_s) - 2, "a healthy viewer starved while others stalled"
        # The stalled viewers were dropped (their slots freed), not buffered for ever: within send_timeout_s
        # of their socket filling; 10 s is the deadline.
        deadline = time.monotonic() + 10.0
        websockets_open = 3  # small telemetry messages: dropped by the ping timeout, later
        while ctx.stream_clients > websockets_open and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        assert ctx.stream_clients <= websockets_open, f"{ctx.stream_clients} stalled clients still held"
    finally:
        for sock in stalled:
            sock.close()
        server.cancel()
        with pytest.raises(asyncio.CancelledError):
            await server
