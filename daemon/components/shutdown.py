"""Before the process exits (Ctrl-C / SIGTERM): land a flying drone first, or leave it hovering, as configured.

``[daemon] shutdown = "land"`` lands it (up to ``shutdown_timeout_s``),
because a drone left hovering over a moving deck drifts off it once the
link dies; ``"hover"`` sends hover and leaves the rest to the drone's own
watchdog.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable

from daemon.components.control import ControlLoop
from daemon.components.events import EventLog
from daemon.core import FlightCore
from daemon.interface import CommandRejected, Mode

LANDED_POLL_S = 0.05  # how often the wait checks the core's flying state; a landing takes seconds


async def land_before_exit(policy: str, timeout_s: float, core: FlightCore, control: ControlLoop, events: EventLog, now: Callable[[], float]) -> str:
    """Carry out ``policy`` (``"land"`` or ``"hover"``) for a flying drone; returns what was done, for the operator."""
    if not core.flying or core.mode is Mode.EMERGENCY:
        return "on the ground"
    if policy == "hover":
        control.hover()
        return "left hovering"
    events.event("safety", core.mode.value, "LAND", "daemon shutting down: landing first")
    with contextlib.suppress(CommandRejected):
        core.land(now())
    control.wake()
    deadline = now() + timeout_s
    while now() < deadline and core.flying:
        await asyncio.sleep(LANDED_POLL_S)
    return "landed" if not core.flying else "still flying after the shutdown timeout"
