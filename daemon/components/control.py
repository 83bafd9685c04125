"""The control loop: ``FlightCore.tick`` at ``[control] rate_hz`` → PCMD, take-off, land and emergency on the driver.

The driver's keep-alive repeats the last PCMD at ~30 Hz, so a late tick
never starves the drone's watchdog. Commands from the console ``wake`` the
loop so they are acted on at once rather than at the next tick; so does a
new vision fix (``[daemon] control_on_fix``), which takes up to a whole
period off the camera-to-command latency. A woken tick moves the next
scheduled one a full period after itself (ticks are never further apart
than a period), and no tick follows another sooner than
``1 / [daemon] control_max_hz``: the rate stays bounded however fast fixes
and commands arrive. A fallen-behind loop (e.g. a GC pause) does not catch
up in a burst. Emergency goes straight to the wire from whichever coroutine
asks (:meth:`send_emergency`).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from daemon.components.events import EventLog
from daemon.components.rates import RateMeter
from daemon.components.recording import Recording
from daemon.core import Actions, FlightCore
from daemon.gamepad import Sticks
from drivers.ardrone2.drone import Drone
from drivers.ardrone2.errors import DriverError
from drivers.ardrone2.navdata import DroneState

EMERGENCY_RESET_TIMEOUT_S = 2.0  # navdata round trips for the drone to leave its emergency state before a take-off
TIMER_SLACK_S = 0.001  # asyncio may fire a timeout up to its clock resolution early: still the scheduled tick
FIX_LATENCIES_KEPT = 2000  # ~1 min of fixes at 30 fps, for `helideck bench latency`


class TickSchedule:
    """When the control loop ticks next: pure arithmetic on the daemon clock, so it can be checked without a loop.

    Scheduled ticks follow an absolute schedule (the mean rate stays at
    ``rate_hz``, a late tick does not shift the ones after it); after a
    stall longer than a period the schedule restarts from now instead of
    catching up in a burst. A tick woken early (a fix, a command) moves the
    next scheduled one a full period after itself. No tick comes sooner than
    ``min_interval`` after the previous one, except one that acts on a new fix
    after a tick that carried none: fixes come at most one per camera frame,
    so they cannot storm the loop, and the bound's wait was the largest part
    of a fix's way to its command (8 ms in 1 fix of 50, ``bench latency``).
    """

    def __init__(self, rate_hz: float, max_hz: float, start_t: float) -> None:
        self.period = 1.0 / rate_hz
        self.min_interval = 1.0 / max(max_hz, rate_hz)
        self.next_t = start_t
        self._last_carried_fix = False

    def ticked(self, t: float, now: float, carried_fix: bool = False) -> float:
        """The tick that began at ``t`` is done (it is ``now``): returns when the next scheduled tick is due."""
        self._last_carried_fix = carried_fix
        if t >= self.next_t - TIMER_SLACK_S:
            self.next_t += self.period
            if self.next_t < now - self.period:
                self.next_t = now
        else:
            self.next_t = t + self.period
        return self.next_t

    def earliest(self, last_t: float, fix_waiting: bool = False) -> float:
        """No tick before this, whatever wakes the loop; a new fix after a tick without one, at once."""
        if fix_waiting and not self._last_carried_fix:
            return last_t
        return last_t + self.min_interval


@dataclass(frozen=True, slots=True)
class FixLatency:
    """One vision fix on its way to a command (daemon clock, s)."""

    frame_t: float  # the frame's last byte reached the driver
    fix_t: float  # its fix reached the flight core
    command_t: float  # the first PCMD computed after it
    vision_cpu_s: float  # the worker's CPU time for the frame


class ControlLoop:
    """``run`` ticks the core; ``last_move`` is the command last sent (``("hover",)`` or ``("move", r, p, g, y)``)."""

    def __init__(
        self,
        rate_hz: float,
        max_hz: float,
        on_fix: bool,
        drone: Drone,
        core: FlightCore,
        recording: Recording,
        events: EventLog,
        meter: RateMeter,
        now: Callable[[], float],
        sticks: Callable[[], Sticks | None],
    ) -> None:
        self._rate_hz, self._max_hz = rate_hz, max_hz
        self._wake_on_fix = on_fix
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
        self.ticks = 0
        self.fix_latencies: deque[FixLatency] = deque(maxlen=FIX_LATENCIES_KEPT)
        self._pending_fix: tuple[float, float, float] | None = None  # (frame_t, fix_t, cpu_s) not yet acted on

    def wake(self) -> None:
        """Tick now: a command has changed what the core wants."""
        self._wake.set()

    def on_fix(self, frame_t: float, fix_t: float, vision_cpu_s: float) -> None:
        """A vision fix of the frame received at ``frame_t`` reached the core at ``fix_t``: act on it (at once, if so configured)."""
        if self._pending_fix is None:  # the oldest fix not yet acted on is the one whose latency counts
            self._pending_fix = (frame_t, fix_t, vision_cpu_s)
        if self._wake_on_fix:
            self._wake.set()

    async def run(self) -> None:
        schedule = TickSchedule(self._rate_hz, self._max_hz, self._now())
        while True:
            self._wake.clear()  # here, not before the wait: a wake-up during the tick is not lost
            t = self._now()
            self._meter.tick(t)
            self.ticks += 1
            if self._last_tick_t is not None:
                self.gap_max_s = max(self.gap_max_s, t - self._last_tick_t)
            self._last_tick_t = t
            sticks = self._sticks()
            if sticks is not None:
                self._core.manual_sticks(sticks.x, sticks.y, sticks.z, sticks.yaw, t)  # fed every tick: silence means "pad gone"
            fix, self._pending_fix = self._pending_fix, None
            actions = self._core.tick(t)
            if fix is not None and actions.move is not None:
                self.fix_latencies.append(FixLatency(fix[0], fix[1], self._now(), fix[2]))
            await self.apply(actions, t)
            self._events.collect_core_transitions()
            self._recording.record_estimates(self._core, t)
            await self._wait(schedule, schedule.ticked(t, self._now(), carried_fix=fix is not None), t)

    async def _wait(self, schedule: TickSchedule, next_t: float, last_t: float) -> None:
        """Until the next scheduled tick or a wake-up, but never before the schedule's earliest."""
        # asyncio.timeout, not wait_for: 3.11's wait_for swallows a cancel that arrives as the wake-up does,
        # and this loop then never ends (the daemon's close hung on it).
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(max(next_t - self._now(), 0.0)):
                await self._wake.wait()
        early = schedule.earliest(last_t, fix_waiting=self._wake_on_fix and self._pending_fix is not None) - self._now()
        if early > 0.0:
            await asyncio.sleep(early)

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
