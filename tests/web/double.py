"""A small in-test FlightDaemonApi for the schema and security tests only.

It keeps a command log and a state counter so a test can prove that a
rejected request changed nothing. Browser and end-to-end tests use the real
daemon and simulator instead.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator
from pathlib import Path

import cv2
import numpy as np

from daemon.interface import (
    CommandRejected,
    GamepadStatus,
    LandingRequest,
    LinkStatus,
    Mode,
    PoseView,
    PreflightCheck,
    PreflightReport,
    Rates,
    RecordingStatus,
    SetPoint,
    SetPointOutOfRange,
    StateSnapshot,
    VelocityCommand,
    VisionConfig,
    VisionProfileUpdate,
    VisionWorkerStatus,
)
from estimation.hsv import HsvProfile

LIMITS = {"x": (-5.0, 5.0), "y": (-5.0, 5.0), "z": (0.0, 10.0), "yaw_deg": (-180.0, 180.0)}


class DaemonDouble:
    def __init__(self, recording: Path | None = None, frame_hz: float = 30.0) -> None:
        self.commands: list[tuple[str, object]] = []
        self.mode = Mode.MANUAL
        self.phase = "IDLE"
        self.flying = False
        self.setpoint: SetPoint | None = None
        self.vision = VisionConfig(pipeline="default", profile="sim", pipelines=["default", "thesis"], profiles=["sim", "indoor", "outdoor"])
        self.recording = recording
        self.frame_hz = frame_hz
        self.t0 = time.monotonic()

    # state -----------------------------------------------------------------
    def snapshot(self) -> StateSnapshot:
        t = time.monotonic() - self.t0
        pose = PoseView(t=t, x=0.1 * np.sin(t), y=0.0, z=1.0, yaw_deg=0.0, std=[0.01, 0.01, 0.02, 0.5], source="ekf")
        return StateSnapshot(
            t=t, wall_time=time.time(), mode=self.mode, phase=self.phase, transitions=[], flying=self.flying,
            link=LinkStatus(connected=True, target="double", simulated=True, navdata_age_s=0.01, navdata_hz=200.0, video_fps=30.0),
            navdata=None, battery_percent=80.0, attitude_deg=[0.0, 0.0, 0.0], altitude_m=1.0, setpoint=self.setpoint,
            fused=pose, baseline=None, vision={"ellipse": pose}, truth=None,
            gamepad=GamepadStatus(connected=False), recording=RecordingStatus(active=self.recording is not None, path=str(self.recording) if self.recording else None),
            vision_worker=VisionWorkerStatus(alive=True, pid=None, restarts=0, pipeline=self.vision.pipeline, fps=10.0, latency_ms=20.0, frames_skipped=0),
            rates=Rates(control_hz=100.0, telemetry_hz=25.0, estimate_hz=10.0, video_fps=30.0, vision_fps=10.0),
        )

    @property
    def state_key(self) -> tuple:
        return (self.mode, self.phase, self.flying, self.setpoint, self.vision, len(self.commands))

    async def telemetry(self) -> AsyncIterator[StateSnapshot]:
        while True:
            yield self.snapshot()
            await asyncio.sleep(0.04)

    async def video_jpeg(self) -> AsyncIterator[bytes]:
        n = 0
        while True:
            image = np.full((90, 160, 3), (n * 7) % 255, np.uint8)
            cv2.putText(image, str(n), (10, 60), cv2.FONT_HERSHEY_SIMPLEX, 1.5, (0, 0, 255), 2)
            yield cv2.imencode(".jpg", image)[1].tobytes()
            n += 1
            await asyncio.sleep(1.0 / self.frame_hz)

    # commands --------------------------------------------------------------
    async def takeoff(self) -> None:
        if self.flying:
            raise CommandRejected("already flying")
        self.flying = True
        self.commands.append(("takeoff", None))

    async def land(self) -> None:
        if not self.flying:
            raise CommandRejected("not flying")
        self.flying = False
        self.commands.append(("land", None))

    async def start_landing(self, request: LandingRequest) -> None:
        if not self.flying:
            raise CommandRejected("not flying")
        self.mode, self.phase = Mode.AUTOLAND, "SEARCH"
        self.commands.append(("landing", request))

    async def abort_landing(self) -> None:
        if self.mode != Mode.AUTOLAND:
            raise CommandRejected("no landing in progress")
        self.mode, self.phase = Mode.SETPOINT, "ABORT"
        self.commands.append(("abort", None))

    async def emergency(self) -> None:
        self.mode, self.flying = Mode.EMERGENCY, False
        self.commands.append(("emergency", None))

    async def set_setpoint(self, setpoint: SetPoint) -> None:
        for name, (low, high) in LIMITS.items():
            value = getattr(setpoint, name)
            if not low <= value <= high:
                raise SetPointOutOfRange(name, value, low, high)
        self.setpoint = setpoint
        self.commands.append(("setpoint", setpoint))

    async def set_mode(self, mode: Mode) -> None:
        if mode == Mode.EMERGENCY:
            raise CommandRejected("use the emergency command")
        self.mode = mode
        self.commands.append(("mode", mode))

    def vision_config(self) -> VisionConfig:
        return self.vision

    async def set_vision_config(self, update: VisionProfileUpdate) -> VisionConfig:
        if update.pipeline is not None and update.pipeline not in self.vision.pipelines:
            raise CommandRejected(f"unknown pipeline {update.pipeline!r}")
        if update.profile is not None and update.profile not in self.vision.profiles:
            raise CommandRejected(f"unknown profile {update.profile!r}")
        self.vision = self.vision.model_copy(update={k: v for k, v in update.model_dump().items() if v is not None})
        self.commands.append(("vision", update))
        return self.vision

    async def external_velocity(self, command: VelocityCommand) -> None:
        for name in ("vx", "vy", "vz"):
            value = getattr(command, name)
            if abs(value) > 1.0:
                raise SetPointOutOfRange(name, value, -1.0, 1.0)
        self.commands.append(("external", command))

    async def save_vision_profile(self, name: str, profile: HsvProfile) -> VisionConfig:
        self.vision = self.vision.model_copy(update={"profiles": sorted({*self.vision.profiles, name})})
        self.commands.append(("save_profile", name))
        return self.vision

    def recording_path(self) -> Path | None:
        return self.recording

    async def preflight(self) -> PreflightReport:
        return PreflightReport(go=True, checks=[PreflightCheck(name="battery", ok=True, value="80 %", limit=">= 40 %", advice="")])
