"""What a planner asks the flight core to do on one tick (a narrow typed message)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from daemon.control.pid import Move, Setpoint


class GuidanceKind(str, enum.Enum):
    SETPOINT = "setpoint"  # fly the PID to ``setpoint``
    MOVE = "move"  # send ``move`` as is (open-loop search, no estimate to close a loop on)
    HOVER = "hover"  # let the drone's autopilot hold position
    LAND = "land"  # send the land command


@dataclass(frozen=True, slots=True)
class Guidance:
    kind: GuidanceKind
    setpoint: Setpoint | None = None
    move: Move | None = None
    local: bool = False  # the set-point is in the search's dead-reckoned local frame, not the pad frame
    look: bool = False  # searching: the set-point is where the camera should look (the core moves the body upwind of it)

    @classmethod
    def hover(cls) -> "Guidance":
        return cls(GuidanceKind.HOVER)

    @classmethod
    def land(cls) -> "Guidance":
        return cls(GuidanceKind.LAND)

    @classmethod
    def to(cls, setpoint: Setpoint) -> "Guidance":
        return cls(GuidanceKind.SETPOINT, setpoint=setpoint)


@dataclass(frozen=True, slots=True)
class Transition:
    """One planner state change, with why it happened (logged, recorded, shown)."""

    t: float
    from_state: str
    to_state: str
    reason: str

    def as_dict(self) -> dict:
        return {"t": self.t, "from": self.from_state, "to": self.to_state, "reason": self.reason}
