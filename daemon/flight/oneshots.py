"""Take-off and land: commands that go on the wire on one tick, unlike the PCMD stream that repeats."""

from __future__ import annotations


class OneShots:
    """The take-off and land commands asked for, and those due on this tick.

    Land is sent once: after it went out (asked for, or decided by a planner
    or a safety rule) it is not sent again until a take-off or a new landing.
    """

    def __init__(self) -> None:
        self._pending: dict[str, str] = {}  # command → reason
        self.land_sent = False
        self.takeoff = False  # due on this tick
        self.land = False

    def request_takeoff(self, reason: str) -> None:
        self.land_sent = False
        self._pending["takeoff"] = reason

    def request_land(self, reason: str) -> None:
        self._pending["land"] = reason

    def cancel(self) -> None:
        self._pending.clear()

    def begin_tick(self, reasons: list[str]) -> None:
        """Make the commands asked for since the last tick due on this one, their reasons appended to ``reasons``."""
        self.takeoff = self.land = False
        if "takeoff" in self._pending:
            self.takeoff = True
            reasons.append(self._pending.pop("takeoff"))
        if "land" in self._pending:
            self.land = True
            self.land_sent = True
            reasons.append(self._pending.pop("land"))

    def land_once(self) -> bool:
        """Land is wanted now: whether it still has to be sent (it is counted as sent from here on)."""
        send = not self.land_sent
        self.land_sent = True
        return send
