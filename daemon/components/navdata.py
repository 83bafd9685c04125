"""The navdata stream: every packet to the flight core and the recording, the newest kept for the console."""

from __future__ import annotations

from collections.abc import Callable

from daemon import recorder as rec
from daemon.components.events import EventLog
from daemon.components.rates import RateMeter, SampleWindow
from daemon.components.recording import Recording, navdata_payload
from daemon.core import FlightCore
from drivers.ardrone2.drone import Drone
from drivers.ardrone2.navdata import Navdata


class NavdataStream:
    """``run`` consumes ``drone.navdata()`` until the connection closes; ``sequences`` keeps the recent packet numbers (gaps are losses)."""

    def __init__(self, drone: Drone, core: FlightCore, recording: Recording, events: EventLog, meter: RateMeter, window_s: float, now: Callable[[], float]) -> None:
        self._drone = drone
        self._core = core
        self._recording = recording
        self._events = events
        self._meter = meter
        self._now = now
        self.latest: Navdata | None = None
        self.sequences = SampleWindow(window_s)

    async def run(self) -> None:
        async for nav in self._drone.navdata():
            t = nav.received_at or self._now()
            self.latest = nav
            self._meter.tick(t)
            self.sequences.add(t, nav.sequence)
            try:
                self._core.on_navdata(nav, t)
            except Exception as error:  # one bad packet must not end the stream (3 s of silence would land the drone)
                self._events.input_error("navdata", error)
            if self._recording.on:
                self._recording.record(rec.NAVDATA_TOPIC, t, navdata_payload(nav))
