"""The thesis §4.4 mapping, driven through real pygame/SDL with a virtual joystick."""

from __future__ import annotations

import asyncio
import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import pytest

from daemon.gamepad import (
    ButtonPressed,
    Gamepad,
    GamepadAction,
    GamepadSettings,
    PadConnected,
    PadLost,
    Sticks,
    SticksMoved,
    apply_dead_zone,
)
from daemon.bench.virtual_pad import SDL, VirtualPad
from tests.conftest import shipped_settings

pytestmark = [pytest.mark.realtime, pytest.mark.skipif(SDL is None, reason="SDL without virtual joysticks")]
GAMEPAD = shipped_settings().gamepad


class PadHarness:
    """Runs Gamepad.events() in a task and collects what it yields."""

    def __init__(self, settings: GamepadSettings) -> None:
        self.gamepad = Gamepad(settings)
        self.events: list = []
        self._task: asyncio.Task | None = None

    async def __aenter__(self) -> "PadHarness":
        async def consume() -> None:
            async for event in self.gamepad.events():
                self.events.append(event)

        self._task = asyncio.create_task(consume())
        await asyncio.sleep(0.05)  # let the gamepad initialise SDL's joystick subsystem
        return self

    async def __aexit__(self, *exc) -> None:
        self._task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await self._task

    async def wait_for(self, predicate, timeout: float = 2.0):
        deadline = asyncio.get_running_loop().time() + timeout
        while asyncio.get_running_loop().time() < deadline:
            for event in self.events:
                if predicate(event):
                    return event
            await asyncio.sleep(0.01)
        raise AssertionError(f"no matching event; got {self.events}")


def test_dead_zone_rescales_without_a_jump() -> None:
    assert apply_dead_zone(0.05, 0.1) == 0.0
    assert apply_dead_zone(-0.1, 0.1) == 0.0
    assert apply_dead_zone(1.0, 0.1) == pytest.approx(1.0)
    assert apply_dead_zone(-1.0, 0.1) == pytest.approx(-1.0)
    assert apply_dead_zone(0.55, 0.1) == pytest.approx(0.5)
    assert 0.0 < apply_dead_zone(0.1001, 0.1) < 0.001


async def test_sticks_follow_thesis_mapping() -> None:
    settings = GAMEPAD.model_copy(update={"dead_zone": 0.05})
    async with PadHarness(settings) as pad_io:
        pad = VirtualPad()
        try:
            await pad_io.wait_for(lambda e: isinstance(e, PadConnected))
            axes = settings.axes
            # Right stick up → forward (+x); SDL reads "up" as negative.
            pad.axis(axes.right_y, -1.0)
            event = await pad_io.wait_for(lambda e: isinstance(e, SticksMoved) and e.sticks.x > 0.9)
            assert event.sticks.y == 0.0 and event.sticks.z == 0.0 and event.sticks.yaw == 0.0
            pad.axis(axes.right_y, 0.0)
            # Right stick right → −y (FLU: y is left).
            pad.axis(axes.right_x, 0.5)
            event = await pad_io.wait_for(lambda e: isinstance(e, SticksMoved) and e.sticks.y < -0.4)
            assert event.sticks.x == 0.0
            pad.axis(axes.right_x, 0.0)
            # Left stick up → climb; left stick left → counter-clockwise yaw.
            pad.axis(axes.left_y, -0.8)
            await pad_io.wait_for(lambda e: isinstance(e, SticksMoved) and e.sticks.z > 0.7)
            pad.axis(axes.left_y, 0.0)
            pad.axis(axes.left_x, -1.0)
            await pad_io.wait_for(lambda e: isinstance(e, SticksMoved) and e.sticks.yaw > 0.9)
            pad.axis(axes.left_x, 0.0)
            await pad_io.wait_for(lambda e: isinstance(e, SticksMoved) and e.sticks == Sticks() and e is pad_io.events[-1])
            # A twitch inside the dead-zone moves nothing.
            count = len(pad_io.events)
            pad.axis(axes.right_y, 0.03)
            await asyncio.sleep(0.05)
            assert len(pad_io.events) == count
        finally:
            pad.unplug()


@pytest.mark.parametrize(
    "button_name, action",
    [
        ("takeoff", GamepadAction.TAKEOFF),
        ("land", GamepadAction.LAND),
        ("emergency", GamepadAction.EMERGENCY),
        ("toggle_mode", GamepadAction.TOGGLE_MODE),
        ("autoland", GamepadAction.AUTOLAND),
    ],
)
async def test_buttons_map_to_actions(button_name: str, action: GamepadAction) -> None:
    settings = GAMEPAD
    async with PadHarness(settings) as pad_io:
        pad = VirtualPad()
        try:
            await pad_io.wait_for(lambda e: isinstance(e, PadConnected))
            pad.press(getattr(settings.buttons, button_name))
            event = await pad_io.wait_for(lambda e: isinstance(e, ButtonPressed))
            assert event.action is action
            assert [e.action for e in pad_io.events if isinstance(e, ButtonPressed)] == [action]
            pad.press(15)  # an unmapped button does nothing
            await asyncio.sleep(0.05)
            assert sum(isinstance(e, ButtonPressed) for e in pad_io.events) == 1
        finally:
            pad.unplug()


async def test_unplug_mid_deflection_reports_loss_and_centres_sticks() -> None:
    """The dead-man rule needs both: the daemon hovers instead of obeying a stale stick."""
    settings = GAMEPAD
    async with PadHarness(settings) as pad_io:
        pad = VirtualPad()
        await pad_io.wait_for(lambda e: isinstance(e, PadConnected))
        pad.axis(settings.axes.right_y, -1.0)
        await pad_io.wait_for(lambda e: isinstance(e, SticksMoved) and e.sticks.x > 0.9)
        pad.unplug()
        await pad_io.wait_for(lambda e: isinstance(e, PadLost))
        last = await pad_io.wait_for(lambda e: isinstance(e, SticksMoved) and e.sticks.is_centred())
        assert pad_io.gamepad.sticks.is_centred() and not pad_io.gamepad.connected
        assert pad_io.events.index(last) > 0
        # Plugging a pad back in is picked up without restarting anything.
        again = VirtualPad()
        try:
            connects = [e for e in pad_io.events if isinstance(e, PadConnected)]
            await pad_io.wait_for(lambda e: isinstance(e, PadConnected) and e not in connects)
            assert pad_io.gamepad.connected
            again.press(settings.buttons.emergency)
            event = await pad_io.wait_for(lambda e: isinstance(e, ButtonPressed))
            assert event.action is GamepadAction.EMERGENCY
        finally:
            again.unplug()
