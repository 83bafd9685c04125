"""The flight daemon: one asyncio process that sees, fuses, flies and lands.

:class:`FlightDaemon` is the facade the web layer, the command line and the
tests use (:class:`FlightDaemonApi`). It owns no flight logic and no stream
of its own: it builds the components of :mod:`daemon.components`, each
owning one stream — navdata, link events, video, vision results, control,
gamepad, ground truth, telemetry, recording — starts their coroutines under
a supervisor that restarts a crashed one, and turns operator commands into
calls on :class:`FlightCore` followed by a control tick at once.

Emergency never waits for any of these: :meth:`emergency` puts the REF bits
on the AT socket before it returns, from whichever coroutine called it.
Shutdown (Ctrl-C / SIGTERM) lands or leaves a flying drone hovering as
``[daemon] shutdown`` says (:mod:`daemon.components.shutdown`); either way
the recording is closed cleanly.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator
from pathlib import Path

import numpy as np

from daemon import recorder as rec
from daemon.components.control import ControlLoop
from daemon.components.events import EventLog
from daemon.components.gamepad_input import GamepadInput
from daemon.components.link import LinkTarget, LinkWatch
from daemon.components.navdata import NavdataStream
from daemon.components.rates import rate_meters
from daemon.components.recording import Recording
from daemon.components.shutdown import land_before_exit
from daemon.components.snapshot import StateAssembler
from daemon.components.tasks import TaskSupervisor
from daemon.components.telemetry import TelemetryPublisher
from daemon.components.truth import TruthOverlay
from daemon.components.video import VideoStream
from daemon.components.vision import TASK_NAME as VISION_TASK
from daemon.components.vision import VisionResults
from daemon.core import FlightCore
from daemon.gamepad import Gamepad
from daemon.interface import (
    CommandRejected,
    FlightDaemonApi,
    LandingRequest,
    Mode,
    PreflightReport,
    SetPoint,
    StateSnapshot,
    Transition,
    VelocityCommand,
    VisionConfig,
    VisionProfileUpdate,
)
from daemon.preflight.runner import PreflightRunner
from daemon.recorder import FlightRecorder
from daemon.vision_worker import PipelineFactory, VisionWorker
from drivers.ardrone2.drone import Drone
from estimation.hsv import HsvProfile

__all__ = ["FlightDaemon", "LinkTarget"]


class DaemonNotStarted(CommandRejected):
    """A command or a state read before ``start()`` (or after ``close()``): there is no drone link."""

    def __init__(self) -> None:
        super().__init__("the flight daemon is not running")


class FlightDaemon(FlightDaemonApi):
    """Implements :class:`FlightDaemonApi`; ``async with FlightDaemon(...)`` starts and stops every coroutine."""

    def __init__(
        self,
        settings,  # noqa: ANN001 - daemon.settings.Settings
        target: LinkTarget,
        *,
        factory: PipelineFactory | None = None,
        pipeline_name: str | None = None,
        record: bool | None = None,
        recording_path: Path | None = None,
        gamepad: bool | None = None,
        core: FlightCore | None = None,
    ) -> None:
        self.settings = settings
        self.target = target
        self.core = core or FlightCore(settings)
        self._use_gamepad = settings.gamepad.enabled if gamepad is None else gamepad
        self._loop: asyncio.AbstractEventLoop | None = None
        self.rates = rate_meters()
        self.tasks = TaskSupervisor(self._on_crash)
        self.recording = Recording(settings.recorder, enabled=settings.recorder.enabled if record is None else record, path=recording_path)
        self.events = EventLog(self.core, self.recording, self.now)
        window_s = settings.preflight.window_s
        self.vision = VisionResults(settings, self.core, self.recording, self.events, self.rates["vision"], self.tasks, window_s, factory=factory, pipeline_name=pipeline_name)
        self.telemetry_publisher = TelemetryPublisher(settings.daemon.snapshot_hz, self.snapshot, self.rates["telemetry"], self.now)
        self.drone: Drone | None = None
        # The drone-bound streams exist from start() on.
        self.navdata: NavdataStream | None = None
        self.video: VideoStream | None = None
        self.control: ControlLoop | None = None
        self.gamepad_input: GamepadInput | None = None
        self.truth: TruthOverlay | None = None
        self.preflight_runner: PreflightRunner | None = None
        self._state: StateAssembler | None = None

    # ------------------------------------------------------------------ lifecycle

    async def __aenter__(self) -> "FlightDaemon":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        await self.vision.start()
        try:
            self.drone = Drone(self.settings.driver, host=self.target.host, ports=self.target.ports)
            await self.drone.connect()
            if self.drone.joined_airborne:  # the driver adopted the drone's state and holds it in the air
                self.events.event("mode", "CONNECTED", "FLYING", "joined a drone already flying: holding it in the air")
            path = await self.recording.start()
            if path is not None:
                self.events.event("recorder", "OFF", "RECORDING", f"recording to {path}")
        except BaseException:
            await self._close_parts()
            raise
        self._build_streams(self.drone)
        spawn = self.tasks.spawn
        spawn("navdata", self.navdata.run)
        spawn("video", self.video.run)
        spawn(VISION_TASK, self.vision.run)
        spawn("control", self.control.run)
        spawn("link", LinkWatch(self.drone, self.events).run)
        spawn("telemetry", self.telemetry_publisher.run)
        if self.gamepad_input is not None:
            self.gamepad_input.start()
            spawn("gamepad", self.gamepad_input.run)
        if self.truth is not None:
            spawn("truth", self.truth.run)
        spawn("preflight", self.preflight_runner.run_when_ready)

    def _build_streams(self, drone: Drone) -> None:
        s, core, recording, events, now = self.settings, self.core, self.recording, self.events, self.now
        window_s = s.preflight.window_s
        self.navdata = NavdataStream(drone, core, recording, events, self.rates["navdata"], window_s, now)
        self.video = VideoStream(drone, core, self.vision, recording, self.rates["video"], s.ekf.video_latency_s, window_s, now)
        if self._use_gamepad:
            self.gamepad_input = GamepadInput(s.gamepad, self, lambda: core.mode, recording, events, now)
        sticks = self.gamepad_input.sticks if self.gamepad_input is not None else (lambda: None)
        self.control = ControlLoop(s.control.rate_hz, s.daemon.control_max_hz, s.daemon.control_on_fix, drone, core, recording, events, self.rates["control"], now, sticks)
        self.vision.on_fix = self.control.on_fix
        if self.target.truth_port:
            self.truth = TruthOverlay(self.target.host, self.target.truth_port, recording, now)
        self.preflight_runner = PreflightRunner(s, self.target, drone, self.navdata, self.video, self.vision, self.gamepad_input, recording.wanted, now)
        self._state = StateAssembler(
            transitions_kept=s.daemon.transitions_kept, target=self.target, drone=drone, core=core, events=events, navdata=self.navdata,
            vision=self.vision, recording=recording, gamepad=self.gamepad_input, truth=self.truth, preflight=self.preflight_runner,
            rates=self.rates, now=now,
        )

    def _on_crash(self, name: str, error: Exception) -> None:
        self.events.event("safety", name, "RESTARTED", f"{name} coroutine crashed and was restarted: {type(error).__name__}: {error}")
        if name == "control" and self.control is not None:
            self.control.hover()

    async def close(self) -> None:
        await self.tasks.close()
        self.telemetry_publisher.close()
        await self._close_parts()

    async def _close_parts(self) -> None:
        if self.control is not None:
            await self.control.close()
        await self.recording.close()
        if self.drone is not None:
            await self.drone.close()
        await self.vision.close()

    async def shutdown(self) -> str:
        """Before exiting: land (or hover) a flying drone as configured; returns what was done."""
        if self.control is None:
            return "on the ground"
        d = self.settings.daemon
        return await land_before_exit(d.shutdown, d.shutdown_timeout_s, self.core, self.control, self.events, self.now)

    def now(self) -> float:
        """The daemon's clock (the event loop's monotonic time): every timestamp it hands out uses it."""
        return self._loop.time() if self._loop is not None else time.monotonic()

    def _started(self) -> ControlLoop:
        if self.control is None:
            raise DaemonNotStarted()
        return self.control

    # ------------------------------------------------------------------ parts, for benchmarks and tests

    @property
    def worker(self) -> VisionWorker | None:
        return self.vision.worker

    @property
    def recorder(self) -> FlightRecorder | None:
        return self.recording.recorder

    @property
    def gamepad(self) -> Gamepad | None:
        return self.gamepad_input.pad if self.gamepad_input is not None else None

    @property
    def emergency_sent_at(self) -> float | None:
        return self.control.emergency_sent_at if self.control is not None else None

    @property
    def control_gap_max_s(self) -> float:
        """Longest pause between control ticks so far; whoever watches it may reset it to 0."""
        return self.control.gap_max_s if self.control is not None else 0.0

    @control_gap_max_s.setter
    def control_gap_max_s(self, value: float) -> None:
        self._started().gap_max_s = value

    # ------------------------------------------------------------------ FlightDaemonApi

    def transition_log(self) -> list[Transition]:
        """Every mode, planner and safety transition of this flight so far, oldest first."""
        return self.events.transition_log()

    def snapshot(self) -> StateSnapshot:
        if self._state is None:
            raise DaemonNotStarted()
        return self._state.snapshot()

    async def telemetry(self) -> AsyncIterator[StateSnapshot]:
        async for snapshot in self.telemetry_publisher.updates():
            yield snapshot

    async def video_jpeg(self) -> AsyncIterator[bytes]:
        async for jpeg in self.vision.jpeg.updates():
            yield jpeg

    async def takeoff(self) -> None:
        control = self._started()
        self.core.takeoff(self.now())
        verdict = self.preflight_runner.verdict
        if verdict is not None and not verdict.go:
            # Not refused: the operator was warned and confirmed; the record says what was known to be wrong.
            self.events.event("safety", "PREFLIGHT_NO_GO", "TAKEOFF", f"take-off on a preflight no-go (failed: {', '.join(verdict.failed)})")
        control.wake()

    async def land(self) -> None:
        control = self._started()
        self.core.land(self.now())
        control.wake()

    async def start_landing(self, request: LandingRequest) -> None:
        control = self._started()
        if not self.core.flying:
            raise CommandRejected("not flying: take off first")
        self.core.start_landing(request.planner, self.now())
        control.wake()

    async def abort_landing(self) -> None:
        control = self._started()
        self.core.abort_landing(self.now())
        control.wake()

    async def emergency(self) -> None:
        """Straight to the wire: no tick, no queue, no vision in between."""
        control = self._started()
        t = self.now()
        await control.send_emergency(t, self.core.emergency(t))

    async def set_setpoint(self, setpoint: SetPoint) -> None:
        control = self._started()
        self.core.set_setpoint((setpoint.x, setpoint.y, setpoint.z), math.radians(setpoint.yaw_deg), self.now())
        control.wake()

    async def set_mode(self, mode: Mode) -> None:
        if mode is Mode.EMERGENCY:
            await self.emergency()
            return
        if mode is Mode.EXTERNAL:
            raise CommandRejected("EXTERNAL mode starts with an external controller's first velocity command")
        control = self._started()
        self.core.set_mode(mode, self.now())
        control.wake()

    def vision_config(self) -> VisionConfig:
        return self.vision.config()

    async def set_vision_config(self, update: VisionProfileUpdate) -> VisionConfig:
        return await self.vision.switch(update)

    async def save_vision_profile(self, name: str, profile: HsvProfile) -> VisionConfig:
        return self.vision.save_profile(name, profile)

    async def external_velocity(self, command: VelocityCommand) -> None:
        t = self.now()
        self.core.external_velocity(command.vx, command.vy, command.vz, math.radians(command.yaw_rate_deg_s), command.hold_s, t)
        self.recording.record(rec.COMMAND_TOPIC, t, {"command": "external_velocity", **command.model_dump()})

    def latest_frame(self) -> np.ndarray | None:
        """A copy of the newest raw BGR camera picture (None before the first): the console's Capture and live masks.

        A copy, so whatever the caller does with it never reaches the picture
        the vision worker and the recorder were handed.
        """
        frame = self.video.latest_frame if self.video is not None else None
        return None if frame is None else frame.copy()

    def recording_path(self) -> Path | None:
        return self.recording.path

    async def preflight(self) -> PreflightReport:
        self._started()
        return await self.preflight_runner.run()
