"""The autonomous landing's phases and its per-tick inputs, shared by the phase machine and its parts."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from estimation.fused import FusedEstimate


class Phase(str, enum.Enum):
    SEARCH = "SEARCH"
    HORIZONTAL_APPROACH = "HORIZONTAL_APPROACH"
    DESCEND = "DESCEND"
    FINAL = "FINAL"
    LANDED = "LANDED"
    GO_AROUND = "GO_AROUND"
    ABORT = "ABORT"
    FALLBACK = "FALLBACK"


TERMINAL = frozenset({Phase.LANDED, Phase.ABORT, Phase.FALLBACK})


@dataclass(frozen=True, slots=True)
class LandingInputs:
    """Everything the state machine looks at on one tick besides the estimate."""

    battery_percent: float | None = None
    landed: bool = False  # the drone's own state says LANDED
    altitude: float | None = None  # body height over the surface by ultrasound (search climb, touchdown)
    local: FusedEstimate | None = None  # dead reckoning from where the search began, while the pad was never seen
