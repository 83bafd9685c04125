"""The control loop: ``FlightCore.tick`` at ``[control] rate_hz`` → PCMD, take-off, land and emergency on the driver.

The driver's keep-alive repeats the last PCMD at ~30 Hz, so a late tick
never starves the drone's watchdog. Commands from the console ``wake`` the
loop so they are acted on at once rather than at the next tick. A fallen-
behind loop (e.g. a GC pause) does not catch up in a burst. Emergency goes
straight to the wire from whichever coroutine asks (:meth:`send_emergency`).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable

from daemon.components.events import EventLog
from daemon.components.rates import RateMeter
from daemon.components.recording import Recording
from daemon.core import Actions, FlightCore
from daemon.gamepad import Sticks
from drivers.ardrone2.drone import Drone
from drivers.ardrone2.errors import DriverError
from drivers.ardrone2.navdata import DroneState

EMERGENCY_RESET_TIMEOUT_S = 2.0  # navdata round trips for the drone to leave its emergency state before a take-off


class ControlLoop:
    """``run`` ticks the core; ``last_move`` is the command last sent (``("hover",)`` or ``("move", r, p, g, y)``)."""

    def __init__(
        self,
        rate_hz: float,
        drone: Drone,
        core: FlightCore,
        recording: Recording,
        events: EventLog,
        meter: RateMeter,
        now: Callable[[], float],
        sticks: Callable[[], Sticks | None],
    ) -> None:
        self._period = 1.0 / rate_hz
        self._drone = drone
        self._core = core
        self._recording = recording
        self._events = events
        self._meter = meter
        self._now = now
        self._sticks = sticks
        self._wake = asyncio.Event()
        self._takeoff_task: asyncio.Task | None = None
        self._last_tick_t: float | None = None
        self.last_move: tuple | None = None
        self.gap_max_s = 0.0  # longest pause between control ticks (reset by whoever watches it)
        self.command_errors = 0
        self.emergency_sent_at: float | None = None

    def wake(self) -> None:
        """Tick now: a command has changed what the core wants."""
        self._wake.set()

    async def run(self) -> None:
        next_t = self._now()
        while True:
            t = self._now()
            self._meter.tick(t)
            if self._last_tick_t is not None:
                self.gap_max_s = max(self.gap_max_s, t - self._last_tick_t)
            self._last_tick_t = t
            sticks = self._sticks()
            if sticks is not None:
                self._core.manual_sticks(sticks.x, sticks.y, sticks.z, sticks.yaw, t)  # fed every tick: silence means "pad gone"
            await self.apply(self._core.tick(t), t)
            self._events.collect_core_transitions()
            self._recording.record_estimates(self._core, t)
            next_t += self._period
            delay = next_t - self._now()
            if delay < -self._period:  # fell behind: don't try to catch up in a burst
                next_t = self._now()
                delay = 0.0
            self._wake.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), max(delay, 0.0))

    async def apply(self, actions: Actions, t: float) -> None:
        try:
            if actions.emergency:
                await self.send_emergency(t, actions)
                return
            if actions.takeoff:
                # Leaving an emergency takes a navdata round trip or two: never inside a control tick.
                if self._takeoff_task is None or self._takeoff_task.done():
                    self._takeoff_task = asyncio.create_task(self._driver_takeoff(), name="daemon-takeoff")
                self._record(t, "takeoff", actions)
            if actions.land:
                await self._drone.land()
                self._record(t, "land", actions)
            if actions.move is not None:
                m = actions.move
                self._drone.move(m.roll, m.pitch, m.gaz, m.yaw)
                current = ("move", round(m.roll, 3), round(m.pitch, 3), round(m.gaz, 3), round(m.yaw, 3))
            else:
                self._drone.hover()
                current = ("hover",)
            if current != self.last_move:
                self.last_move = current
                self._record(t, current[0], actions)
        except DriverError as error:
            self.command_errors += 1
            self._events.event("safety", "COMMAND", "FAILED", f"driver refused a command: {error}")

    async def send_emergency(self, t: float, actions: Actions) -> None:
        """REF emergency bits on the wire before this returns: no tick, no queue, no vision in between."""
        await self._drone.emergency()
        self.emergency_sent_at = self._now()
        self._record(t, "emergency", actions)

    def hover(self) -> None:
        """Hover now (the loop crashed and is being restarted)."""
        self._drone.hover()

    async def close(self) -> None:
        if self._takeoff_task is not None:
            self._takeoff_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._takeoff_task

    def _record(self, t: float, command: str, actions: Actions) -> None:
        self._recording.record_command(t, command, self._core.mode.value, actions)

    async def _driver_takeoff(self) -> None:
        try:
            nav = self._drone.latest
            if nav is not None and DroneState.EMERGENCY in nav.state:
                await self._drone.reset_emergency()  # the driver makes the rising edge itself
                await self._drone.wait_for(lambda n: DroneState.EMERGENCY not in n.state, EMERGENCY_RESET_TIMEOUT_S)
            await self._drone.takeoff()
        except DriverError as error:
            self.command_errors += 1
            self._events.event("safety", "TAKEOFF", "FAILED", f"take-off failed: {error}")
