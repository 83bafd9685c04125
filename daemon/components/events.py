"""The runtime's own transitions (worker, link, gamepad, recorder, crashed loops) beside the flight core's.

The core logs mode, planner and safety transitions of the flight logic; the
runtime adds what only it sees. Both go to the log, the recording and the
console, always with the reason.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable, Sequence

from daemon import recorder as rec
from daemon.components.recording import Recording
from daemon.core import CoreTransition, FlightCore
from daemon.interface import Transition

log = logging.getLogger(__name__)

EVENTS_KEPT = 200  # the runtime's own transitions kept for the console; older ones are in the recording
INPUT_ERROR_LOG_EVERY = 100  # a stream of bad input is logged on its first and then every 100th rejection


def core_transition(tr: CoreTransition) -> Transition:
    return Transition(t=tr.t, kind=tr.kind, source=tr.from_state, target=tr.to_state, reason=tr.reason)


class EventLog:
    """``event`` logs one runtime transition; ``transition_log`` merges them with the core's, oldest first."""

    def __init__(self, core: FlightCore, recording: Recording, now: Callable[[], float]) -> None:
        self._core = core
        self._recording = recording
        self._now = now
        self._events: deque[Transition] = deque(maxlen=EVENTS_KEPT)
        self._core_seen = 0
        self.input_errors: dict[str, int] = {}

    def event(self, kind: str, source: str, target: str, reason: str) -> None:
        transition = Transition(t=self._now(), kind=kind if kind in ("mode", "planner", "safety") else "safety", source=source, target=target, reason=reason)
        self._events.append(transition)
        log.info("%s: %s → %s (%s)", kind, source, target, reason)
        self._recording.record(rec.EVENT_TOPIC, transition.t, transition)

    def input_error(self, source: str, error: Exception) -> None:
        """Count a rejected input; log the first of each kind and then every 100th, not every one."""
        count = self.input_errors.get(source, 0) + 1
        self.input_errors[source] = count
        if count == 1 or count % INPUT_ERROR_LOG_EVERY == 0:
            self.event("safety", source.upper(), "INPUT_REJECTED", f"{source} input #{count} rejected: {type(error).__name__}: {error}")

    def collect_core_transitions(self) -> None:
        """Log and record the core's transitions made since the last call."""
        transitions = self._core.transitions
        for tr in transitions[self._core_seen :]:
            log.info("%s: %s → %s (%s)", tr.kind, tr.from_state, tr.to_state, tr.reason)
            self._recording.record(rec.TRANSITION_TOPIC, tr.t, tr.as_dict())
        self._core_seen = len(transitions)

    def transition_log(self) -> list[Transition]:
        """Every mode, planner and safety transition of this flight so far, oldest first."""
        return sorted([core_transition(tr) for tr in self._core.transitions] + list(self._events), key=lambda tr: tr.t)

    def recent(self, core_transitions: Sequence[CoreTransition], kept: int) -> list[Transition]:
        """The last ``kept`` of the core's (as given by its snapshot) and the runtime's transitions together."""
        merged = [core_transition(tr) for tr in core_transitions[-kept:]] + list(self._events)
        return sorted(merged, key=lambda tr: tr.t)[-kept:]
