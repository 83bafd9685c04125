"""The flight recorder writes MCAP that the mcap reader opens, with Foxglove-typed channels."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader

from daemon.recorder import (
    CAMERA_TOPIC,
    CHANNELS,
    FUSED_TOPIC,
    NAVDATA_TOPIC,
    TRANSITION_TOPIC,
    FlightRecorder,
    decode_jpeg_payload,
    read_recording,
    to_jsonable,
)
from estimation.fused import EstimateSource, FusedEstimate
from tests.conftest import shipped_settings

RECORDER = shipped_settings().recorder


def test_to_jsonable_handles_numpy_dataclasses_and_non_finite() -> None:
    estimate = FusedEstimate(1.5, np.array([1.0, 2.0, 3.0]), np.zeros(3), 0.1, np.eye(7), EstimateSource.VISION, math.inf)
    value = to_jsonable(estimate)
    assert value["position"] == [1.0, 2.0, 3.0] and value["source"] == "vision" and value["vision_age_s"] is None
    json.dumps(value, allow_nan=False)  # strict JSON


async def test_recording_opens_with_channels_and_messages(tmp_path) -> None:
    path = tmp_path / "flight.mcap"
    image = np.zeros((360, 640, 3), np.uint8)
    cv2.circle(image, (320, 180), 40, (0, 255, 0), -1)
    jpeg = cv2.imencode(".jpg", image)[1].tobytes()
    async with FlightRecorder(RECORDER.model_copy(update={"flush_s": 0.01}), path=path) as recorder:
        for i in range(50):
            recorder.record(NAVDATA_TOPIC, 10.0 + i * 0.005, {"altitude_m": 1.0 + i, "velocity": np.array([0.1, 0.0, 0.0])})
        recorder.record_frame(10.1, jpeg)
        recorder.record(TRANSITION_TOPIC, 10.2, {"kind": "planner", "source": "SEARCH", "target": "DESCEND", "reason": "centred"})
        with pytest.raises(ValueError, match="unknown recorder topic"):
            recorder.record("/nope", 0.0, {})
    assert recorder.messages == 52 and recorder.dropped == 0
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        topics = {channel.topic: summary.schemas[channel.schema_id] for channel in summary.channels.values()}
        assert set(topics) == set(CHANNELS)
        assert topics[CAMERA_TOPIC].name == "foxglove.CompressedImage" and topics[CAMERA_TOPIC].encoding == "jsonschema"
        assert summary.statistics.message_count == 52
    messages = list(read_recording(path))
    assert [m.t for m in messages] == sorted(m.t for m in messages)
    frame = next(m for m in messages if m.topic == CAMERA_TOPIC)
    assert frame.payload["format"] == "jpeg" and set(frame.payload) >= {"timestamp", "frame_id", "data"}
    decoded = cv2.imdecode(np.frombuffer(decode_jpeg_payload(frame.payload), np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == image.shape and decoded[180, 320, 1] > 200
    navdata = [m for m in messages if m.topic == NAVDATA_TOPIC]
    assert navdata[3].payload["altitude_m"] == 4.0 and navdata[3].t == pytest.approx(10.015)
    assert FUSED_TOPIC not in {m.topic for m in messages}


async def test_frames_are_rate_limited(tmp_path) -> None:
    async with FlightRecorder(RECORDER.model_copy(update={"frame_hz": 10}), path=tmp_path / "f.mcap") as recorder:
        kept = [t for t in np.arange(0.0, 1.0, 1 / 30) if recorder.wants_frame(float(t))]
    assert 9 <= len(kept) <= 11


async def test_full_buffer_drops_oldest_and_counts(tmp_path) -> None:
    recorder = FlightRecorder(RECORDER.model_copy(update={"buffer_messages": 100, "flush_s": 5.0}), path=tmp_path / "f.mcap")
    await recorder.start()
    for i in range(150):
        recorder.record(NAVDATA_TOPIC, float(i), {"i": i})
    await recorder.close()
    assert recorder.dropped == 50 and recorder.messages == 100
    assert [m.payload["i"] for m in read_recording(tmp_path / "f.mcap")][0] == 50
