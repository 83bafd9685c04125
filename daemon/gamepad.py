"""The pilot's PS4 pad (thesis §4.4), read with pygame's joystick API from a coroutine.

Mapping, as the thesis: left stick up/down → z speed, left stick
left/right → yaw rate, right stick up/down → x, right stick left/right → y,
Cross take-off, Circle land, R1 emergency stop, L1 toggles manual /
set-point control, Start (Options on a PS4 pad) starts the automated
landing. Indices are configuration (``[gamepad]``) because SDL numbers a
PS4 pad differently depending on its driver.

pygame is polled (``pygame.event.get`` never blocks) at ``poll_hz`` from a
coroutine instead of a thread, so an emergency press costs at most one poll
period plus a hop to the control loop. Hot-plug comes from SDL's
JOYDEVICEADDED / JOYDEVICEREMOVED events; losing the pad is reported as an
event so the daemon can apply the dead-man rule (hover).
"""

from __future__ import annotations

import asyncio
import os
from collections.abc import AsyncIterator
from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class GamepadAxes(BaseModel):
    """SDL axis indices (pygame's PS4 layout by default)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    left_x: int = Field(ge=0)
    left_y: int = Field(ge=0)
    right_x: int = Field(ge=0)
    right_y: int = Field(ge=0)


class GamepadButtons(BaseModel):
    """SDL button indices (pygame's PS4 layout by default: Cross 0, Circle 1, Options 6, L1 9, R1 10)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    takeoff: int = Field(ge=0, description="Cross")
    land: int = Field(ge=0, description="Circle")
    emergency: int = Field(ge=0, description="R1")
    toggle_mode: int = Field(ge=0, description="L1")
    autoland: int = Field(ge=0, description="Start / Options")


class GamepadSettings(BaseModel):
    """``[gamepad]``: which pad inputs mean what, and how they are filtered."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    enabled: bool
    poll_hz: float = Field(gt=0.0, le=1000.0, description="event polls per second")
    dead_zone: float = Field(ge=0.0, lt=1.0, description="stick deflection read as zero")
    autoland_planner: Literal["autonomous", "thesis"] = Field(description="landing that Start begins")
    axes: GamepadAxes
    buttons: GamepadButtons


class GamepadAction(StrEnum):
    TAKEOFF = "takeoff"
    LAND = "land"
    EMERGENCY = "emergency"
    TOGGLE_MODE = "toggle_mode"
    AUTOLAND = "autoland"


@dataclass(frozen=True, slots=True)
class Sticks:
    """Stick deflections as FLU commands in [-1, 1]: forward, left, up, counter-clockwise."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw: float = 0.0

    def is_centred(self) -> bool:
        return self.x == 0.0 and self.y == 0.0 and self.z == 0.0 and self.yaw == 0.0


@dataclass(frozen=True, slots=True)
class ButtonPressed:
    action: GamepadAction
    at: float  # s, loop time the press was read


@dataclass(frozen=True, slots=True)
class SticksMoved:
    sticks: Sticks
    at: float


@dataclass(frozen=True, slots=True)
class PadConnected:
    name: str
    at: float


@dataclass(frozen=True, slots=True)
class PadLost:
    """The active pad went away: the daemon must stop obeying its last stick position."""

    name: str
    at: float


GamepadEvent = ButtonPressed | SticksMoved | PadConnected | PadLost


def apply_dead_zone(value: float, dead_zone: float) -> float:
    """Zero inside the dead-zone, then rescale so full deflection stays ±1 (no jump at the edge)."""
    magnitude = abs(value)
    if magnitude <= dead_zone:
        return 0.0
    scaled = (min(magnitude, 1.0) - dead_zone) / (1.0 - dead_zone)
    return scaled if value > 0 else -scaled


def sticks_from_axes(axes: dict[int, float], settings: GamepadSettings) -> Sticks:
    """SDL axes (right/down positive) → FLU commands (forward/left/up/CCW positive)."""

    def axis(index: int) -> float:
        return apply_dead_zone(axes.get(index, 0.0), settings.dead_zone)

    # Negate everything: pushing a stick up or left reads negative in SDL.
    return Sticks(
        x=-axis(settings.axes.right_y) or 0.0,
        y=-axis(settings.axes.right_x) or 0.0,
        z=-axis(settings.axes.left_y) or 0.0,
        yaw=-axis(settings.axes.left_x) or 0.0,
    )


class Gamepad:
    """One pad at a time; the first one plugged in is used, another takes over when it leaves."""

    def __init__(self, settings: GamepadSettings) -> None:
        self._settings = settings
        self._buttons = {
            settings.buttons.takeoff: GamepadAction.TAKEOFF,
            settings.buttons.land: GamepadAction.LAND,
            settings.buttons.emergency: GamepadAction.EMERGENCY,
            settings.buttons.toggle_mode: GamepadAction.TOGGLE_MODE,
            settings.buttons.autoland: GamepadAction.AUTOLAND,
        }
        self._pads: dict[int, object] = {}  # instance id → pygame Joystick
        self._active: int | None = None
        self._axes: dict[int, float] = {}
        self.sticks = Sticks()
        self._pygame = None

    @property
    def connected(self) -> bool:
        return self._active is not None

    @property
    def name(self) -> str | None:
        if self._active is None:
            return None
        return self._pads[self._active].get_name()

    def start(self) -> None:
        """Initialise SDL's joystick subsystem now (pads plugged in before this are reported as added)."""
        if self._pygame is not None:
            return
        # No window is ever opened; SDL only needs a video driver for its event queue.
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        # Without this SDL drops joystick events while another window has focus.
        os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame

        pygame.display.init()
        pygame.joystick.init()
        self._pygame = pygame

    async def events(self) -> AsyncIterator[GamepadEvent]:
        """Poll pygame until cancelled, yielding what the pilot did."""
        self.start()
        pygame = self._pygame
        loop = asyncio.get_running_loop()
        period = 1.0 / self._settings.poll_hz
        try:
            while True:
                now = loop.time()
                for event in pygame.event.get():
                    for out in self._handle(event, now):
                        yield out
                await asyncio.sleep(period)
        finally:
            self._pads.clear()
            self._active = None
            self._pygame = None
            pygame.joystick.quit()

    def _handle(self, event, now: float) -> list[GamepadEvent]:  # noqa: ANN001 - pygame.event.Event
        pygame = self._pygame
        if event.type == pygame.JOYDEVICEADDED:
            pad = pygame.joystick.Joystick(event.device_index)
            self._pads[pad.get_instance_id()] = pad
            if self._active is None:
                self._active = pad.get_instance_id()
                self._axes.clear()
                return [PadConnected(pad.get_name(), now)]
            return []
        if event.type == pygame.JOYDEVICEREMOVED:
            pad = self._pads.pop(event.instance_id, None)
            if event.instance_id != self._active:
                return []
            name = pad.get_name() if pad is not None else "gamepad"
            self._active = next(iter(self._pads), None)
            self._axes.clear()
            out: list[GamepadEvent] = [PadLost(name, now)]
            if not self.sticks.is_centred():
                self.sticks = Sticks()
                out.append(SticksMoved(self.sticks, now))
            if self._active is not None:
                out.append(PadConnected(self._pads[self._active].get_name(), now))
            return out
        if getattr(event, "instance_id", None) != self._active:
            return []
        if event.type == pygame.JOYBUTTONDOWN:
            action = self._buttons.get(event.button)
            return [ButtonPressed(action, now)] if action is not None else []
        if event.type == pygame.JOYAXISMOTION:
            self._axes[event.axis] = float(event.value)
            sticks = sticks_from_axes(self._axes, self._settings)
            if sticks != self.sticks:
                self.sticks = sticks
                return [SticksMoved(sticks, now)]
        return []
