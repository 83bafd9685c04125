"""External controllers (thesis §4.7): subscribe to the fused estimate, fly by velocity, always behind the limits and the e-stop.

The controller here is a plain proportional velocity law in its own
coroutine speaking the console's WebSocket, as a DDPG node would.
"""

from __future__ import annotations

import asyncio
import contextlib
import json

import pytest
import websockets

from daemon.interface import CommandRejected, Mode, SetPointOutOfRange, VelocityCommand
from tests.daemon.harness import control_lateness_allowed, flight, wait_until
from tests.metronome import Metronome
from web.app import create_app
from web.server import bind_socket, serve

pytestmark = [pytest.mark.timeout(180), pytest.mark.realtime]

HOVER = """
name = "external"
[start]
position = [0.0, 0.0, 1.5]
flying = true
"""


@contextlib.asynccontextmanager
async def console(daemon, settings):  # noqa: ANN001
    web = settings.web.model_copy(update={"host": "127.0.0.1", "port": 0})
    sock = bind_socket("127.0.0.1", 0)
    task = asyncio.create_task(serve(create_app(daemon, web, token=None, pad=settings.pad), "127.0.0.1", 0, sock=sock))
    try:
        yield sock.getsockname()[1]
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await task


async def test_external_controller_flies_to_a_target_over_websocket(settings, tmp_path) -> None:
    target = (0.5, 0.0, 1.5)
    async with flight(settings, HOVER, tmp_path) as (daemon, sim, truth), console(daemon, settings) as port:
        await wait_until(lambda: (f := daemon.snapshot().fused) is not None and f.source.endswith("vision"), 30, "vision fixes")
        async with websockets.connect(f"ws://127.0.0.1:{port}/api/external", origin=f"http://127.0.0.1:{port}") as ws:
            replies = []
            deadline = asyncio.get_running_loop().time() + 25.0
            reached = 0
            while asyncio.get_running_loop().time() < deadline and reached < 20:
                view = json.loads(await ws.recv())
                if "error" in view:
                    replies.append(view)
                    continue
                fused = view["fused"]
                if fused is None:
                    continue
                error = [target[0] - fused["x"], target[1] - fused["y"], target[2] - fused["z"]]
                command = {axis: max(-0.4, min(0.4, 0.8 * e)) for axis, e in zip(("vx", "vy", "vz"), error)}
                await ws.send(json.dumps({**command, "hold_s": 0.3}))
                reached = reached + 1 if max(abs(e) for e in error) < 0.1 else 0
            assert not replies, replies
            assert daemon.core.mode is Mode.EXTERNAL
            x, y, z = truth.latest["body_position_l"]
            assert abs(x - target[0]) < 0.15 and abs(y - target[1]) < 0.15 and abs(z - target[2]) < 0.2, (x, y, z)
            # Beyond the configured limit: refused on the socket, nothing changes.
            await ws.send(json.dumps({"vx": 5.0}))
            while "error" not in (reply := json.loads(await ws.recv())):
                pass
            assert reply["error"] == "out of range" and "vx" in reply["detail"]
        # The controller went silent: the command expires and the drone hovers.
        await wait_until(lambda: daemon.control.last_move == ("hover",), 5, "hover after the external command expired")  # hold_s 0.3: a deadline only
        assert any("external controller silent" in w for w in daemon.snapshot().warnings)


async def test_external_commands_are_behind_limits_and_the_emergency_stop(settings, tmp_path) -> None:
    async with flight(settings, HOVER, tmp_path) as (daemon, sim, truth):
        await wait_until(lambda: daemon.snapshot().fused is not None, 30, "an estimate")
        limit = settings.control.max_external_velocity
        with pytest.raises(SetPointOutOfRange) as refused:
            await daemon.external_velocity(VelocityCommand(vx=limit * 1.5))
        assert refused.value.field == "vx" and daemon.core.mode is not Mode.EXTERNAL
        await daemon.external_velocity(VelocityCommand(vy=0.2, hold_s=1.0))
        assert daemon.core.mode is Mode.EXTERNAL
        await daemon.emergency()
        with pytest.raises(CommandRejected, match="EMERGENCY"):
            await daemon.external_velocity(VelocityCommand(vy=0.2))
        await wait_until(lambda: truth.latest["state_bits"] & (1 << 31), 5, "the simulator in emergency")


async def test_take_off_again_after_an_emergency(settings, tmp_path) -> None:
    """EMERGENCY is left only by a new take-off, which resets the drone's emergency state first."""
    async with flight(settings, HOVER, tmp_path) as (daemon, sim, truth), Metronome(0.005) as beat:
        await wait_until(lambda: truth.latest and truth.latest["ctrl_state"] in ("FLYING", "HOVERING"), 20, "flying")
        await daemon.emergency()
        await wait_until(lambda: truth.latest["ctrl_state"] == "LANDED" or truth.latest["state_bits"] & (1 << 31), 5, "emergency")
        await wait_until(lambda: truth.latest["height_above_surface"] < 0.1, 10, "the drone on the deck")
        daemon.control_gap_max_s = 0.0
        await daemon.takeoff()
        await wait_until(lambda: truth.latest["ctrl_state"] in ("TAKEOFF", "FLYING", "HOVERING") and not truth.latest["state_bits"] & (1 << 31), 15, "take-off after the emergency")
        assert daemon.core.mode is Mode.MANUAL
        # Resetting the emergency takes navdata round trips, never inside a tick: the control loop paused no
        # longer than the loop itself allowed it.
        limit = control_lateness_allowed(settings, beat)
        assert daemon.control_gap_max_s <= limit, f"the emergency reset blocked the control loop for {daemon.control_gap_max_s:.3f} s"
