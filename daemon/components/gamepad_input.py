"""The gamepad (thesis §4.4): buttons become the daemon's own commands, sticks go to the control loop.

Buttons go through the same :class:`FlightDaemonApi` commands as the
console, so a refusal is the same refusal (logged, not raised). The sticks
are read by the control loop on every tick only while the pad is connected:
when it is lost they stop arriving, and MANUAL hovers (dead-man).
"""

from __future__ import annotations

from collections.abc import Callable

from daemon import recorder as rec
from daemon.components.events import EventLog
from daemon.components.recording import Recording
from daemon.gamepad import ButtonPressed, Gamepad, GamepadAction, GamepadSettings, PadConnected, PadLost, Sticks, SticksMoved
from daemon.interface import CommandRejected, FlightDaemonApi, GamepadStatus, LandingRequest, Mode


class GamepadInput:
    """``pad`` is the pygame-backed :class:`Gamepad`; ``run`` turns its events into commands and transitions."""

    def __init__(self, settings: GamepadSettings, commands: FlightDaemonApi, mode: Callable[[], Mode], recording: Recording, events: EventLog, now: Callable[[], float]) -> None:
        self._settings = settings
        self._commands = commands
        self._mode = mode
        self._recording = recording
        self._events = events
        self._now = now
        self.pad = Gamepad(settings)

    def start(self) -> None:
        self.pad.start()

    def sticks(self) -> Sticks | None:
        """The sticks while the pad is connected, else None (the control loop then feeds nothing)."""
        return self.pad.sticks if self.pad.connected else None

    async def run(self) -> None:
        async for event in self.pad.events():
            t = self._now()
            if isinstance(event, ButtonPressed):
                await self._on_button(event.action)
            elif isinstance(event, PadConnected):
                self._events.event("mode", "NO_PAD", "PAD", f"gamepad connected: {event.name}")
            elif isinstance(event, PadLost):
                # Dead-man: the control loop stops feeding sticks, so MANUAL hovers.
                self._events.event("safety", "PAD", "NO_PAD", f"gamepad lost: {event.name}; sticks released")
            elif isinstance(event, SticksMoved) and self._recording.on:
                s = event.sticks
                self._recording.record(rec.COMMAND_TOPIC, t, {"command": "sticks", "x": s.x, "y": s.y, "z": s.z, "yaw": s.yaw})

    async def _on_button(self, action: GamepadAction) -> None:
        commands = self._commands
        try:
            if action is GamepadAction.EMERGENCY:
                await commands.emergency()
            elif action is GamepadAction.TAKEOFF:
                await commands.takeoff()
            elif action is GamepadAction.LAND:
                await commands.land()
            elif action is GamepadAction.AUTOLAND:
                await commands.start_landing(LandingRequest(planner=self._settings.autoland_planner))
            elif action is GamepadAction.TOGGLE_MODE:
                await commands.set_mode(Mode.SETPOINT if self._mode() is Mode.MANUAL else Mode.MANUAL)
        except CommandRejected as error:
            self._events.event("mode", "GAMEPAD", "REJECTED", f"{action.value}: {error.reason}")


def gamepad_status(gamepad: GamepadInput | None) -> GamepadStatus:
    """What the console shows; a daemon started without a gamepad reports one never connected."""
    if gamepad is None:
        return GamepadStatus(connected=False, name=None, sticks=[0.0, 0.0, 0.0, 0.0])
    s = gamepad.pad.sticks
    return GamepadStatus(connected=gamepad.pad.connected, name=gamepad.pad.name, sticks=[s.x, s.y, s.z, s.yaw])
