"""The PS4 mapping flying the simulator: a virtual SDL pad through the daemon's real pygame loop."""

from __future__ import annotations

import asyncio
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import pytest

from daemon.bench.virtual_pad import SDL, VirtualPad
from daemon.interface import Mode
from tests.daemon.harness import flight, transitions, wait_until
from tests.metronome import Metronome

pytestmark = [pytest.mark.timeout(180), pytest.mark.realtime, pytest.mark.skipif(SDL is None, reason="SDL without virtual joysticks")]

ON_DECK = """
name = "gamepad"
[start]
position = [0.0, 0.0, 0.0]
flying = false
"""


async def test_pad_takes_off_moves_setpoint_dead_man_and_emergency(settings, tmp_path) -> None:
    buttons, axes = settings.gamepad.buttons, settings.gamepad.axes
    async with flight(settings, ON_DECK, tmp_path, gamepad=True) as (daemon, sim, truth), Metronome(0.005) as beat:
        pad = VirtualPad()
        try:
            await wait_until(lambda: daemon.gamepad.connected, 5, "the pad")
            pad.press(buttons.takeoff)  # Cross
            await wait_until(lambda: truth.latest["ctrl_state"] in ("FLYING", "HOVERING") and truth.latest["height_above_surface"] > 0.6, 30, "take-off from Cross")
            await wait_until(lambda: daemon.snapshot().fused is not None, 20, "an estimate")
            pad.press(buttons.toggle_mode)  # L1: manual → set-point
            await wait_until(lambda: daemon.core.mode is Mode.SETPOINT, 5, "SETPOINT from L1")
            z0 = daemon.core.setpoint.position[2]
            pushed = time.perf_counter()
            pad.axis(axes.left_y, -1.0)  # left stick up: the set-point climbs
            await asyncio.sleep(1.0)
            pad.axis(axes.left_y, 0.0)
            held = time.perf_counter() - pushed  # >= 1 s; more when the machine is loaded
            await asyncio.sleep(0.2)  # the release is read (a poll) and applied (a tick)
            climbed = daemon.core.setpoint.position[2] - z0
            # stick_speed for as long as the stick was held; the push and the release are each read up to a
            # poll and a control tick late, and either may wait out a loop stall (measured): that much either way.
            slack = 2 * (1.0 / settings.gamepad.poll_hz + 1.0 / settings.control.rate_hz + beat.stall_s) + 0.05
            expected = settings.control.stick_speed * held
            assert abs(climbed - expected) <= settings.control.stick_speed * slack, f"set-point moved {climbed:.2f} m in {held:.2f} s at full stick, expected {expected:.2f}"
            pad.press(buttons.toggle_mode)  # L1 again: back to manual
            await wait_until(lambda: daemon.core.mode is Mode.MANUAL, 5, "MANUAL from L1")
            pad.axis(axes.right_y, -0.5)  # right stick forward: PCMD pitch forward
            await wait_until(lambda: daemon.control.last_move and daemon.control.last_move[0] == "move" and daemon.control.last_move[2] > 0, 5, "a forward PCMD")
            pad.unplug()  # dead-man: the pad is gone mid-deflection
            lost_at = asyncio.get_running_loop().time()
            await wait_until(lambda: daemon.control.last_move == ("hover",), 5, "hover after losing the pad")
            print(f"dead-man hover {asyncio.get_running_loop().time() - lost_at:.2f} s after the pad was lost")
            assert any(tr.target == "NO_PAD" for tr in transitions(daemon, "safety"))
            pad = VirtualPad()  # plugged back in
            await wait_until(lambda: daemon.gamepad.connected, 5, "the pad again")
            pad.press(buttons.emergency)  # R1
            await wait_until(lambda: truth.latest["state_bits"] & (1 << 31), 5, "the simulator in emergency from R1")
            assert daemon.core.mode is Mode.EMERGENCY
        finally:
            pad.unplug()
