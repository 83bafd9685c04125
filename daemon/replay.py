"""Re-run estimation offline on a flight recording and compare it with what was recorded.

The recording holds the camera frames (JPEG), every navdata packet's SI
fields, the vision results, the estimates and, from the simulator, the
ground truth. Replaying feeds the frames through a freshly built pipeline
and the navdata plus those new vision results through a fresh
:class:`FlightCore`, with time taken from the recording, so a change to the
estimators can be judged on real flights without flying again. Truth, when
present, is only compared against, never fed in.
"""

from __future__ import annotations

import bisect
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from daemon import recorder as rec
from daemon.core import FlightCore
from daemon.errors import CommandError
from daemon.vision_factory import pipeline_factory
from drivers.ardrone2.navdata import CtrlState, DroneState, FluState, Navdata


@dataclass
class ErrorStats:
    """Distances between two position series (m)."""

    errors: list[float] = field(default_factory=list)

    def add(self, a: np.ndarray, b: np.ndarray) -> None:
        self.errors.append(float(np.linalg.norm(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))))

    def summary(self) -> dict:
        if not self.errors:
            return {"n": 0}
        e = np.array(self.errors)
        return {"n": int(e.size), "median_m": float(np.median(e)), "p95_m": float(np.percentile(e, 95)), "max_m": float(e.max())}


def navdata_from_record(payload: dict, t: float) -> Navdata:
    """Rebuild the parts of a navdata packet the flight core reads from its recorded SI fields."""
    flu = None
    if payload.get("velocity") is not None and payload.get("roll") is not None:
        vx, vy, vz = payload["velocity"]
        flu = FluState(payload["roll"], payload["pitch"], payload["yaw"], vx, vy, vz, payload.get("altitude") or 0.0)
    ctrl = payload.get("ctrl_state")
    ctrl_state = CtrlState[ctrl] if isinstance(ctrl, str) and ctrl in CtrlState.__members__ else None
    return Navdata(
        header=0x55667788,
        state=DroneState(int(payload.get("state", 0))),
        sequence=int(payload.get("sequence", 0)),
        vision_flag=0,
        options={},
        checksum=0,
        received_at=t,
        flu=flu,
        ctrl_state=ctrl_state,
        battery_percent=payload.get("battery_percent"),
    )


class _TruthTrack:
    def __init__(self) -> None:
        self.times: list[float] = []
        self.positions: list[np.ndarray] = []

    def add(self, t: float, payload: dict) -> None:
        position = payload.get("body_position_l")
        if position is not None:
            self.times.append(t)
            self.positions.append(np.asarray(position[:3], dtype=float))

    def at(self, t: float, tolerance_s: float = 0.05) -> np.ndarray | None:
        if not self.times:
            return None
        i = bisect.bisect_left(self.times, t)
        best = min((j for j in (i - 1, i) if 0 <= j < len(self.times)), key=lambda j: abs(self.times[j] - t))
        return self.positions[best] if abs(self.times[best] - t) <= tolerance_s else None


def replay(path: Path, settings, pipeline: str | None = None, profile: str | None = None) -> dict:  # noqa: ANN001 - Settings
    """Replay ``path`` and return the summary printed by ``helideck replay``."""
    if not path.is_file():
        raise CommandError(f"recording {path} does not exist")
    try:
        messages = list(rec.read_recording(path))
    except Exception as error:  # the mcap reader raises several types for a damaged file
        raise CommandError(f"{path} is not a readable MCAP recording: {type(error).__name__}: {error}") from None
    factory = pipeline_factory(settings, pipeline, profile)
    vision = factory()
    core = FlightCore(settings)
    truth = _TruthTrack()
    for m in messages:
        if m.topic == rec.TRUTH_TOPIC:
            truth.add(m.t, m.payload)
    recorded_vision = {round(m.t, 6): m.payload for m in messages if m.topic == rec.VISION_TOPIC}

    vision_vs_recorded, vision_vs_truth = ErrorStats(), ErrorStats()
    fused_vs_recorded, fused_vs_truth, recorded_fused_vs_truth = ErrorStats(), ErrorStats(), ErrorStats()
    frames = detections = recorded_detections = 0
    cpu_s = 0.0
    for m in messages:
        if m.topic == rec.NAVDATA_TOPIC:
            core.on_navdata(navdata_from_record(m.payload, m.t), m.t)
        elif m.topic == rec.CAMERA_TOPIC:
            image = cv2.imdecode(np.frombuffer(rec.decode_jpeg_payload(m.payload), np.uint8), cv2.IMREAD_COLOR)
            if image is None:
                continue
            frames += 1
            started = time.process_time()
            # As the daemon does: the attitude at the frame's capture, a video latency before its reception.
            result = vision.process(image, core.attitude_at(m.t - settings.ekf.video_latency_s) or (0.0, 0.0), m.t)
            cpu_s += time.process_time() - started
            core.on_vision(result, m.t)
            if result.estimate is not None:
                detections += 1
            if result.estimate is not None and result.estimate.kind == "pose":  # only a full pose compares in the pad frame
                position = result.estimate.position
                recorded = recorded_vision.get(round(m.t, 6))
                if recorded is not None and recorded.get("estimate") and recorded["estimate"].get("x") is not None:
                    e = recorded["estimate"]
                    vision_vs_recorded.add(position, [e["x"], e["y"], e["z"]])
                true = truth.at(m.t - settings.ekf.video_latency_s)
                if true is not None:
                    vision_vs_truth.add(position, true)
            if (recorded := recorded_vision.get(round(m.t, 6))) is not None and recorded.get("estimate"):
                recorded_detections += 1
        elif m.topic == rec.FUSED_TOPIC:
            replayed = core.fused_estimate(m.t)
            recorded_position = m.payload.get("position")
            true = truth.at(m.t)
            if replayed is not None and recorded_position is not None:
                fused_vs_recorded.add(replayed.position, recorded_position)
            if replayed is not None and true is not None:
                fused_vs_truth.add(replayed.position, true)
            if recorded_position is not None and true is not None:
                recorded_fused_vs_truth.add(recorded_position, true)
    topics: dict[str, int] = {}
    for m in messages:
        topics[m.topic] = topics.get(m.topic, 0) + 1
    duration = (messages[-1].t - messages[0].t) if messages else 0.0
    return {
        "file": str(path),
        "duration_s": duration,
        "messages": topics,
        "pipeline": f"{factory.pipeline}/{factory.profile}",
        "frames": frames,
        "detections": detections,
        "recorded_detections_on_these_frames": recorded_detections,
        "vision_cpu_ms_per_frame": cpu_s / frames * 1000.0 if frames else None,
        "vision_vs_recorded": vision_vs_recorded.summary(),
        "vision_vs_truth": vision_vs_truth.summary(),
        "fused_vs_recorded": fused_vs_recorded.summary(),
        "fused_vs_truth": fused_vs_truth.summary(),
        "recorded_fused_vs_truth": recorded_fused_vs_truth.summary(),
        "transitions": [tr.as_dict() for tr in core.transitions],
        "has_truth": bool(truth.times),
    }

