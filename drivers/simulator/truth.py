"""Ground truth of the simulator and its loopback channel.

The truth is *not* part of the AR.Drone protocol: it is served on its own
TCP port (``[sim.ports] truth``, 5560 by default) as JSON lines, one object
per line, ``truth_hz`` times per simulated second. Only evaluation code and
the console's sim overlay read it; the daemon's estimators never do.

Line format (SI units, radians; ``*_l`` in the pad frame L, ``*_w`` in the
sea-fixed world frame W)::

    {"type": "truth", "time_s": 12.34, "ctrl_state": "HOVERING", "state_bits": 25166981,
     "battery_percent": 97.1, "body_position_l": [x, y, z], "body_rpy_l": [roll, pitch, yaw],
     "body_velocity_l": [vx, vy, vz], "body_position_w": [...], "body_rpy_w": [...],
     "body_velocity_w": [...], "deck_position_w": [...], "deck_rpy_w": [...],
     "deck_velocity_w": [...], "wind_w": [...], "surface": "deck", "height_above_surface": 1.02}

``body_velocity_l`` is the body's velocity relative to the deck, expressed in L.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from dataclasses import asdict, dataclass, fields

from estimation.errors import HelideckError

Vector = tuple[float, float, float]


class TruthError(HelideckError):
    """A ground-truth line could not be decoded (the message says which field)."""


@dataclass(frozen=True, slots=True)
class GroundTruth:
    time_s: float
    ctrl_state: str
    state_bits: int
    battery_percent: float
    body_position_l: Vector
    body_rpy_l: Vector
    body_velocity_l: Vector
    body_position_w: Vector
    body_rpy_w: Vector
    body_velocity_w: Vector
    deck_position_w: Vector
    deck_rpy_w: Vector
    deck_velocity_w: Vector
    wind_w: Vector
    surface: str
    height_above_surface: float

    def to_json(self) -> str:
        return json.dumps({"type": "truth", **asdict(self)}, separators=(",", ":"))

    @staticmethod
    def from_json(line: str | bytes) -> "GroundTruth":
        try:
            data = json.loads(line)
        except (ValueError, UnicodeDecodeError) as error:
            raise TruthError(f"ground-truth line is not JSON: {error}") from None
        if not isinstance(data, dict) or data.get("type") != "truth":
            raise TruthError("ground-truth line is not an object of type 'truth'")
        values = {}
        for item in fields(GroundTruth):
            if item.name not in data:
                raise TruthError(f"ground-truth line lacks {item.name!r}")
            value = data[item.name]
            values[item.name] = tuple(float(v) for v in value) if isinstance(value, list) else value
        return GroundTruth(**values)


async def truth_stream(host: str, port: int) -> AsyncIterator[GroundTruth]:
    """Connect to a running simulator's truth channel and yield each line as it arrives."""
    reader, writer = await asyncio.open_connection(host, port)
    try:
        while line := await reader.readline():
            yield GroundTruth.from_json(line)
    finally:
        writer.close()
        try:
            await writer.wait_closed()
        except (ConnectionError, OSError):
            pass
