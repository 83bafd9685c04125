"""The flight recording as the streams see it: one ``record`` that is a no-op when not recording.

Owns the :class:`FlightRecorder`'s life and the payloads each stream writes
(navdata, vision results, commands, estimates, camera JPEGs). Camera frames
are JPEG-encoded off the event loop, one at a time: a frame due while the
previous one is still being encoded is skipped, never queued.
"""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from daemon import recorder as rec
from daemon.core import Actions, FlightCore
from daemon.interface import RecordingStatus
from daemon.recorder import FlightRecorder, RecorderSettings
from daemon.vision_worker import VisionOutput
from drivers.ardrone2.navdata import CtrlState, Navdata
from estimation.vision_types import PoseEstimate


class Recording:
    """``start`` opens the MCAP file when recording is wanted; every writer calls ``record`` regardless."""

    def __init__(self, settings: RecorderSettings, *, enabled: bool, path: Path | None) -> None:
        self._settings = settings
        self._enabled = enabled
        self._path = path
        self.recorder: FlightRecorder | None = None
        self._encoding: asyncio.Task | None = None

    @property
    def wanted(self) -> bool:
        """This flight is to be recorded (``start`` opens the file)."""
        return self._enabled

    @property
    def on(self) -> bool:
        """Recording now: callers skip building costly payloads otherwise."""
        return self.recorder is not None

    @property
    def path(self) -> Path | None:
        return self.recorder.path if self.recorder is not None else None

    async def start(self) -> Path | None:
        """Open the recording (if wanted); returns its path."""
        if not self._enabled:
            return None
        self.recorder = FlightRecorder(self._settings, path=self._path)
        await self.recorder.start()
        return self.recorder.path

    async def close(self) -> None:
        if self._encoding is not None:
            self._encoding.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._encoding
        if self.recorder is not None:
            await self.recorder.close()

    def record(self, topic: str, t: float, payload: Any) -> None:
        if self.recorder is not None:
            self.recorder.record(topic, t, payload)

    def record_command(self, t: float, command: str, mode: str, actions: Actions) -> None:
        if self.recorder is None:
            return
        payload: dict[str, Any] = {"command": command, "mode": mode, "reasons": list(actions.reasons)}
        if actions.move is not None:
            payload["move"] = actions.move
        self.recorder.record(rec.COMMAND_TOPIC, t, payload)

    def record_estimates(self, core: FlightCore, t: float) -> None:
        if self.recorder is None:
            return
        fused = core.fused_estimate(t)
        if fused is not None:
            self.recorder.record(rec.FUSED_TOPIC, t, fused.as_dict())
        baseline = core.baseline_estimate(t)
        if baseline is not None:
            self.recorder.record(rec.BASELINE_TOPIC, t, baseline.as_dict())

    def offer_frame(self, image: np.ndarray, t: float) -> None:
        """Record this camera frame if one is due (``[recorder] frame_hz``) and no encoding is under way."""
        recorder = self.recorder
        if recorder is None or not recorder.wants_frame(t) or (self._encoding is not None and not self._encoding.done()):
            return
        self._encoding = asyncio.create_task(self._record_frame(image, t), name="daemon-record-frame")

    async def _record_frame(self, image: np.ndarray, t: float) -> None:
        """JPEG-encode off the loop (cv2 releases the GIL), then hand to the recorder."""
        quality = self._settings.jpeg_quality
        ok, jpeg = await asyncio.to_thread(cv2.imencode, ".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
        if ok and self.recorder is not None:
            self.recorder.record_frame(t, jpeg.tobytes())

    def status(self) -> RecordingStatus:
        recorder = self.recorder
        return RecordingStatus(
            active=bool(recorder is not None and recorder.active),
            path=str(recorder.path) if recorder is not None and recorder.path else None,
            messages=recorder.messages if recorder is not None else 0,
            bytes=recorder.bytes if recorder is not None else 0,
        )


# ---------------------------------------------------------------------- payloads


def ctrl_name(value: Any) -> str:
    """The drone's major state by name (``UNKNOWN`` when absent or not one the SDK defines)."""
    try:
        return CtrlState(value).name
    except (ValueError, TypeError):
        return "UNKNOWN" if value is None else str(value)


def navdata_payload(nav: Navdata) -> dict:
    f = nav.flu
    return {
        "t": nav.received_at,
        "sequence": nav.sequence,
        "state": int(nav.state),
        "ctrl_state": ctrl_name(nav.ctrl_state),
        "battery_percent": nav.battery_percent,
        "roll": f.roll if f else None,
        "pitch": f.pitch if f else None,
        "yaw": f.yaw if f else None,
        "altitude": f.altitude if f else None,
        "velocity": [f.vx, f.vy, f.vz] if f else None,
    }


def vision_payload(output: VisionOutput) -> dict:
    result = output.result
    payload: dict[str, Any] = {
        "t": output.meta.capture_t,
        "frame_number": output.meta.frame_number,
        "roll": output.meta.roll,
        "pitch": output.meta.pitch,
        "duration_s": output.duration_s,
        "done_t": output.done_t,
        "error": output.error,
    }
    if result is not None:
        payload["pipeline"] = result.pipeline
        payload["method"] = result.method
        payload["note"] = result.note
        payload["estimate"] = _pose_dict(result.estimate)
        payload["per_method"] = {name: _pose_dict(est) for name, est in result.per_method.items()}
    return payload


def _pose_dict(estimate: PoseEstimate | None) -> dict | None:
    if estimate is None:
        return None
    return {
        "timestamp": estimate.timestamp,
        "kind": estimate.kind,
        "x": estimate.x,
        "y": estimate.y,
        "z": estimate.z,
        "yaw": estimate.yaw,
        "covariance": np.asarray(estimate.covariance).tolist(),
        "methods": list(estimate.methods),
        "residual_px": estimate.residual_px,
        "relative_position_body": None if estimate.relative_position_body is None else np.asarray(estimate.relative_position_body).tolist(),
        "relative_covariance": None if estimate.relative_covariance is None else np.asarray(estimate.relative_covariance).tolist(),
        "hypotheses": [_pose_dict(h) for h in estimate.hypotheses],
    }
