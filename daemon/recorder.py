"""The flight recorder: every flight to one MCAP file that Foxglove opens.

Channels are JSON with JSON schemas (``jsonschema`` encoding): the camera as
``foxglove.CompressedImage`` (JPEG, base64 in JSON as Foxglove expects), and
helideck's own messages for navdata, estimates, commands, transitions and
the simulator's ground truth. Writing happens in batches off the event loop
(``asyncio.to_thread``) so a slow disk can never delay a control tick or an
emergency stop; if the disk stalls long enough to fill the buffer, the
oldest messages are dropped and counted rather than growing memory.
"""

from __future__ import annotations

import asyncio
import base64
import dataclasses
import enum
import json
import math
import time
from collections import deque
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

CAMERA_TOPIC = "/camera/bottom"
NAVDATA_TOPIC = "/navdata"
FUSED_TOPIC = "/estimate/fused"
BASELINE_TOPIC = "/estimate/baseline"
VISION_TOPIC = "/vision"
COMMAND_TOPIC = "/commands"
TRANSITION_TOPIC = "/transitions"
TRUTH_TOPIC = "/sim/truth"
EVENT_TOPIC = "/events"

_COMPRESSED_IMAGE_SCHEMA = {
    "title": "foxglove.CompressedImage",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
    },
}


def _object_schema(title: str, description: str) -> dict:
    return {"title": title, "description": description, "type": "object", "properties": {"t": {"type": "number", "description": "s, daemon monotonic clock"}}}


# topic → (schema name, JSON schema)
CHANNELS: dict[str, tuple[str, dict]] = {
    CAMERA_TOPIC: ("foxglove.CompressedImage", _COMPRESSED_IMAGE_SCHEMA),
    NAVDATA_TOPIC: ("helideck.Navdata", _object_schema("helideck.Navdata", "navdata in FLU/SI")),
    FUSED_TOPIC: ("helideck.FusedEstimate", _object_schema("helideck.FusedEstimate", "EKF estimate with covariance")),
    BASELINE_TOPIC: ("helideck.FusedEstimate", _object_schema("helideck.FusedEstimate", "thesis filter + dead reckoning")),
    VISION_TOPIC: ("helideck.VisionResult", _object_schema("helideck.VisionResult", "one processed frame")),
    COMMAND_TOPIC: ("helideck.Command", _object_schema("helideck.Command", "operator commands and PCMD outputs")),
    TRANSITION_TOPIC: ("helideck.Transition", _object_schema("helideck.Transition", "mode/planner/safety transition with reason")),
    TRUTH_TOPIC: ("helideck.GroundTruth", _object_schema("helideck.GroundTruth", "simulator ground truth (never fed to estimators)")),
    EVENT_TOPIC: ("helideck.Event", _object_schema("helideck.Event", "link, worker and recorder events")),
}


class RecorderSettings(BaseModel):
    """``[recorder]``: where flights go and how much of the camera is kept."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    enabled: bool
    directory: str = Field(description="relative to the working directory")
    frame_hz: float = Field(ge=0.0, le=60.0, description="camera frames kept per second (0: none)")
    jpeg_quality: int = Field(ge=10, le=100)
    flush_s: float = Field(gt=0.0, le=5.0, description="batch period of the writer")
    buffer_messages: int = Field(ge=100, description="messages held while the disk is slow; oldest dropped beyond")
    chunk_bytes: int = Field(ge=1 << 14)


def to_jsonable(value: Any) -> Any:
    """Dataclasses, numpy and enums → plain JSON values; NaN/inf → None (JSON has neither)."""
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, enum.Enum):
        return to_jsonable(value.value)
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    if isinstance(value, BaseModel):
        return to_jsonable(value.model_dump(mode="json"))
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, deque)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, (bytes, bytearray)):
        return base64.b64encode(bytes(value)).decode("ascii")
    return str(value)


def new_recording_path(directory: Path, now: datetime | None = None) -> Path:
    stamp = (now or datetime.now(timezone.utc)).strftime("%Y%m%dT%H%M%SZ")
    path = directory / f"flight-{stamp}.mcap"
    serial = 1
    while path.exists():
        serial += 1
        path = directory / f"flight-{stamp}-{serial}.mcap"
    return path


class FlightRecorder:
    """``record(topic, t, payload)`` never blocks; a writer task batches messages to disk."""

    def __init__(self, settings: RecorderSettings, path: Path | None = None, clock_offset_s: float | None = None) -> None:
        self._settings = settings
        self.path = path
        # Daemon times are monotonic; MCAP log times are wall-clock ns so Foxglove shows real dates.
        self._offset = clock_offset_s if clock_offset_s is not None else time.time() - time.monotonic()
        self._pending: deque[tuple[str, float, Any]] = deque(maxlen=settings.buffer_messages)
        self._writer = None
        self._file = None
        self._channel_ids: dict[str, int] = {}
        self._task: asyncio.Task | None = None
        self._last_frame_t = -math.inf
        self.messages = 0
        self.bytes = 0
        self.dropped = 0
        self.active = False

    async def __aenter__(self) -> "FlightRecorder":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> None:
        from mcap.writer import CompressionType, Writer

        if self.path is None:
            directory = Path(self._settings.directory)
            directory.mkdir(parents=True, exist_ok=True)
            self.path = new_recording_path(directory)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        try:
            compression = CompressionType.ZSTD
            import zstandard  # noqa: F401
        except ImportError:
            compression = CompressionType.NONE
        self._writer = Writer(self._file, chunk_size=self._settings.chunk_bytes, compression=compression)
        self._writer.start(profile="", library="helideck")
        for topic, (schema_name, schema) in CHANNELS.items():
            schema_id = self._writer.register_schema(name=schema_name, encoding="jsonschema", data=json.dumps(schema).encode())
            self._channel_ids[topic] = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)
        self.active = True
        self._task = asyncio.create_task(self._drain_forever(), name="recorder")

    def record(self, topic: str, t: float, payload: Any) -> None:
        """Queue one message; ``payload`` is anything :func:`to_jsonable` understands."""
        if not self.active:
            return
        if topic not in CHANNELS:
            raise ValueError(f"unknown recorder topic {topic!r}")
        if len(self._pending) == self._pending.maxlen:
            self.dropped += 1
        self._pending.append((topic, t, payload))

    def wants_frame(self, t: float) -> bool:
        """Rate-limit camera frames to ``frame_hz`` (encoding costs CPU)."""
        if not self.active or self._settings.frame_hz <= 0:
            return False
        if t - self._last_frame_t < 1.0 / self._settings.frame_hz:
            return False
        self._last_frame_t = t
        return True

    def record_frame(self, t: float, jpeg: bytes, frame_id: str = "bottom_camera") -> None:
        self.record(CAMERA_TOPIC, t, _CompressedImage(jpeg, frame_id))

    async def _drain_forever(self) -> None:
        while True:
            await asyncio.sleep(self._settings.flush_s)
            await self._drain()

    async def _drain(self) -> None:
        if not self._pending:
            return
        batch = list(self._pending)
        self._pending.clear()
        await asyncio.to_thread(self._write_batch, batch)

    def _write_batch(self, batch: list[tuple[str, float, Any]]) -> None:
        for topic, t, payload in batch:
            wall_ns = int((t + self._offset) * 1e9)
            if isinstance(payload, _CompressedImage):
                message = {
                    "timestamp": {"sec": wall_ns // 1_000_000_000, "nsec": wall_ns % 1_000_000_000},
                    "frame_id": payload.frame_id,
                    "data": base64.b64encode(payload.jpeg).decode("ascii"),
                    "format": "jpeg",
                    "t": t,
                }
            else:
                message = to_jsonable(payload)
                if isinstance(message, dict):
                    message.setdefault("t", t)
                else:
                    message = {"t": t, "value": message}
            data = json.dumps(message, separators=(",", ":")).encode()
            self._writer.add_message(channel_id=self._channel_ids[topic], log_time=wall_ns, publish_time=wall_ns, data=data, sequence=self.messages)
            self.messages += 1
            self.bytes += len(data)

    async def close(self) -> None:
        if not self.active:
            return
        self.active = False
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
        await self._drain()
        await asyncio.to_thread(self._finish)

    def _finish(self) -> None:
        self._writer.finish()
        self._file.close()


@dataclasses.dataclass(frozen=True, slots=True)
class _CompressedImage:
    jpeg: bytes
    frame_id: str


# --------------------------------------------------------------------------- reading


@dataclasses.dataclass(frozen=True, slots=True)
class RecordedMessage:
    topic: str
    t: float  # daemon clock of the message
    log_time_ns: int
    payload: dict


def read_recording(path: Path, topics: set[str] | None = None):
    """Yield :class:`RecordedMessage` in log-time order (decoded JSON; camera data stays base64)."""
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for _schema, channel, message in reader.iter_messages(topics=list(topics) if topics else None, log_time_order=True):
            payload = json.loads(message.data)
            yield RecordedMessage(channel.topic, float(payload.get("t", 0.0)), message.log_time, payload)


def decode_jpeg_payload(payload: dict) -> bytes:
    return base64.b64decode(payload["data"])
