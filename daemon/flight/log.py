"""The flight core's transitions: every mode, planner and safety change, in order, each with its reason."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from daemon.control.guidance import Transition

TransitionKind = Literal["mode", "planner", "safety"]


@dataclass(frozen=True, slots=True)
class CoreTransition:
    """A mode, planner or safety change with its reason (``kind`` says which)."""

    t: float
    kind: TransitionKind
    from_state: str
    to_state: str
    reason: str

    def as_dict(self) -> dict:
        return {"t": self.t, "kind": self.kind, "from": self.from_state, "to": self.to_state, "reason": self.reason}


class TransitionLog:
    """One list for the console and the recording: the core's own changes and the planner's, copied in as they appear."""

    def __init__(self) -> None:
        self.entries: list[CoreTransition] = []
        self._planner_seen = 0  # how many of the current planner's transitions are already copied

    def add(self, t: float, kind: TransitionKind, from_state: str, to_state: str, reason: str) -> None:
        self.entries.append(CoreTransition(t, kind, from_state, to_state, reason))

    def new_planner(self) -> None:
        """A new planner starts its own list from the beginning."""
        self._planner_seen = 0

    def copy_planner(self, planner_transitions: Sequence[Transition]) -> None:
        """Copy the planner's transitions made since the last call."""
        new = planner_transitions[self._planner_seen :]
        self._planner_seen = len(planner_transitions)
        for tr in new:
            self.entries.append(CoreTransition(tr.t, "planner", tr.from_state, tr.to_state, tr.reason))
