"""The link to the drone: where it is, and its events (no navdata for ``link_loss_timeout_s``, and its return).

The flight core reacts to navdata silence by its own timestamps; the watch
only tells the operator and the recording, with reasons, when and for how
long the link was gone.
"""

from __future__ import annotations

from dataclasses import dataclass

from daemon.components.events import EventLog
from drivers.ardrone2.drone import Drone, LinkLost, LinkRestored
from drivers.ardrone2.settings import DriverPorts


@dataclass(frozen=True, slots=True)
class LinkTarget:
    """Where the drone is: a real AR.Drone or the simulator, reached through the same sockets."""

    host: str
    ports: DriverPorts
    simulated: bool
    truth_port: int | None = None  # simulator's ground-truth TCP port (display and recording only)


class LinkWatch:
    def __init__(self, drone: Drone, events: EventLog) -> None:
        self._drone = drone
        self._events = events

    async def run(self) -> None:
        async for event in self._drone.link_events():
            if isinstance(event, LinkLost):
                self._events.event("safety", "LINK_OK", "LINK_LOST", f"no navdata for {event.silent_for_s:.2f} s")
            elif isinstance(event, LinkRestored):
                self._events.event("safety", "LINK_LOST", "LINK_OK", f"navdata back after {event.outage_s:.2f} s")
