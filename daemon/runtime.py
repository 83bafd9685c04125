"""The flight daemon: one asyncio process that sees, fuses, flies and lands.

:class:`FlightDaemon` wires the parts together and owns no flight logic:

- navdata coroutine: every packet → :class:`FlightCore` and the recorder;
- video coroutine: every decoded frame → the vision worker's latest-frame
  slot (never a queue) and, rate-limited, the recorder;
- vision coroutine: worker results (stamped with the frame's reception
  time) → FlightCore; worker deaths are logged while the core falls back to
  dead reckoning and the worker restarts;
- control coroutine: ``FlightCore.tick`` at ``[control] rate_hz`` → PCMD,
  take-off, land (the driver's keep-alive repeats the last PCMD at ~30 Hz);
- gamepad, link events, ground truth (simulator only, display and the
  recording only — never an estimator) and the telemetry publisher.

Emergency never waits for any of these: :meth:`emergency` puts the REF bits
on the AT socket before it returns, from whichever coroutine called it.

Shutdown (Ctrl-C / SIGTERM): with ``[daemon] shutdown = "land"`` a flying
drone is landed first (up to ``shutdown_timeout_s``), because a drone left
hovering over a moving deck drifts off it when the link dies; with
``"hover"`` the daemon sends hover and exits, and the drone's own watchdog
keeps it hovering. Either way the recording is closed cleanly.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
from collections import deque
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from daemon import recorder as rec
from daemon.broadcast import Latest
from daemon.core import Actions, CoreTransition, FlightCore
from daemon.gamepad import ButtonPressed, Gamepad, GamepadAction, PadConnected, PadLost, SticksMoved
from daemon.interface import (
    CommandRejected,
    FlightDaemonApi,
    GamepadStatus,
    LandingRequest,
    LinkStatus,
    Mode,
    NavdataView,
    PoseView,
    Rates,
    RecordingStatus,
    SetPoint,
    StateSnapshot,
    Transition,
    VelocityCommand,
    VisionConfig,
    VisionProfileUpdate,
    VisionWorkerStatus,
)
from daemon.recorder import FlightRecorder
from daemon.vision_factory import PIPELINES, pipeline_factory
from daemon.vision_worker import FrameMeta, PipelineFactory, VisionOutput, VisionWorker, WorkerDied, WorkerStarted
from drivers.ardrone2.drone import Drone, LinkLost, LinkRestored
from drivers.ardrone2.errors import DriverError
from drivers.ardrone2.navdata import CtrlState, DroneState, Navdata
from drivers.ardrone2.settings import DriverPorts
from estimation.fused import FusedEstimate
from estimation.vision_types import PoseEstimate, VisionResult

log = logging.getLogger(__name__)

_FUSED_INDICES = [0, 1, 2, 6]  # (x, y, z, yaw) rows of the 7×7 (x, y, z, vx, vy, vz, yaw) covariance


@dataclass(frozen=True, slots=True)
class LinkTarget:
    """Where the drone is: a real AR.Drone or the simulator, reached through the same sockets."""

    host: str
    ports: DriverPorts
    simulated: bool
    truth_port: int | None = None  # simulator's ground-truth TCP port (display and recording only)


class RateMeter:
    """Events per second over a sliding window (for the console's figures)."""

    def __init__(self, window_s: float = 2.0) -> None:
        self._window = window_s
        self._times: deque[float] = deque()

    def tick(self, t: float) -> None:
        self._times.append(t)
        while self._times and t - self._times[0] > self._window:
            self._times.popleft()

    def rate(self, now: float) -> float:
        while self._times and now - self._times[0] > self._window:
            self._times.popleft()
        if len(self._times) < 2:
            return 0.0
        return (len(self._times) - 1) / max(self._times[-1] - self._times[0], 1e-6)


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
        self._vision_pipeline = settings.vision.pipeline
        self._vision_profile = settings.vision.profile
        self._factory = factory or pipeline_factory(settings)
        self._pipeline_name = pipeline_name or self._vision_pipeline
        self._record = settings.recorder.enabled if record is None else record
        self._recording_path = recording_path
        self._use_gamepad = settings.gamepad.enabled if gamepad is None else gamepad
        self.drone: Drone | None = None
        self.worker: VisionWorker | None = None
        self.recorder: FlightRecorder | None = None
        self.gamepad: Gamepad | None = None
        self._tasks: list[asyncio.Task] = []
        self._loop: asyncio.AbstractEventLoop | None = None
        self._wake = asyncio.Event()
        self._telemetry: Latest[StateSnapshot] = Latest()
        self._jpeg: Latest[bytes] = Latest()
        self._nav: Navdata | None = None
        self._vision_result: VisionResult | None = None
        self._vision_t: float | None = None
        self._truth: dict | None = None
        self._events: deque[Transition] = deque(maxlen=200)  # the runtime's own (worker, link, pad)
        self._core_seen = 0
        self._last_move: tuple | None = None
        self._raw_jpeg_t = -math.inf
        self._latest_frame: np.ndarray | None = None  # newest raw camera picture (the console's tuning panel)
        self._frame_encoding = False
        self.rates = {name: RateMeter() for name in ("navdata", "video", "vision", "control", "telemetry")}
        self.emergency_sent_at: float | None = None
        self._last_tick_t: float | None = None
        self.control_gap_max_s = 0.0  # longest pause between control ticks (reset by whoever watches it)
        self.command_errors = 0
        self.input_errors: dict[str, int] = {}
        self._takeoff_task: asyncio.Task | None = None

    # ------------------------------------------------------------------ lifecycle

    async def __aenter__(self) -> "FlightDaemon":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self.worker = VisionWorker(self._factory, self.settings.daemon.vision_worker, self._pipeline_name)
        await self.worker.start(wait_ready=False)  # spawning + importing OpenCV takes a while; fly meanwhile
        try:
            self.drone = Drone(self.settings.driver, host=self.target.host, ports=self.target.ports)
            await self.drone.connect()
            if self.drone.joined_airborne:  # the driver adopted the drone's state and holds it in the air
                self._event("mode", "CONNECTED", "FLYING", "joined a drone already flying: holding it in the air")
            if self._record:
                self.recorder = FlightRecorder(self.settings.recorder, path=self._recording_path)
                await self.recorder.start()
                self._event("recorder", "OFF", "RECORDING", f"recording to {self.recorder.path}")
        except BaseException:
            await self._close_parts()
            raise
        spawn = self._spawn
        spawn(self._navdata_loop, "navdata")
        spawn(self._video_loop, "video")
        spawn(self._vision_loop, "vision")
        spawn(self._control_loop, "control")
        spawn(self._link_loop, "link")
        spawn(self._telemetry_loop, "telemetry")
        if self._use_gamepad:
            self.gamepad = Gamepad(self.settings.gamepad)
            self.gamepad.start()
            spawn(self._gamepad_loop, "gamepad")
        if self.target.truth_port:
            spawn(lambda: self._truth_loop(self.target.truth_port), "truth")

    def _spawn(self, make: Callable[[], Any], name: str) -> None:
        task = asyncio.create_task(self._guarded(make, name), name=f"daemon-{name}")
        self._tasks.append(task)

    async def _guarded(self, make: Callable[[], Any], name: str) -> None:
        """Run a coroutine; if it crashes, report it and start it again (a dead control loop is no option)."""
        while True:
            try:
                await make()
                return  # the stream ended (e.g. the drone connection closed)
            except asyncio.CancelledError:
                raise
            except Exception as error:
                log.exception("daemon coroutine %s crashed; restarting it", name)
                self._event("safety", name, "RESTARTED", f"{name} coroutine crashed and was restarted: {type(error).__name__}: {error}")
                if name == "control" and self.drone is not None:
                    self.drone.hover()
                await asyncio.sleep(0.1)

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks.clear()
        self._telemetry.close()
        self._jpeg.close()
        await self._close_parts()

    async def _close_parts(self) -> None:
        if self.recorder is not None:
            await self.recorder.close()
        if self.drone is not None:
            await self.drone.close()
        if self.worker is not None:
            await self.worker.close()

    async def shutdown(self) -> str:
        """Before exiting: land (or hover) a flying drone as configured; returns what was done."""
        if self.drone is None or not self.core.flying or self.core.mode is Mode.EMERGENCY:
            return "on the ground"
        if self.settings.daemon.shutdown == "hover":
            self.drone.hover()
            return "left hovering"
        self._event("safety", self.core.mode.value, "LAND", "daemon shutting down: landing first")
        with contextlib.suppress(CommandRejected):
            self.core.land(self._now())
        self._wake.set()
        deadline = self._now() + self.settings.daemon.shutdown_timeout_s
        while self._now() < deadline and self.core.flying:
            await asyncio.sleep(0.05)
        return "landed" if not self.core.flying else "still flying after the shutdown timeout"

    def _now(self) -> float:
        return self._loop.time() if self._loop is not None else time.monotonic()

    # ------------------------------------------------------------------ coroutines

    async def _navdata_loop(self) -> None:
        async for nav in self.drone.navdata():
            t = nav.received_at or self._now()
            self._nav = nav
            self.rates["navdata"].tick(t)
            try:
                self.core.on_navdata(nav, t)
            except Exception as error:  # one bad packet must not end the stream (3 s of silence would land the drone)
                self._input_error("navdata", error)
            if self.recorder is not None:
                self.recorder.record(rec.NAVDATA_TOPIC, t, navdata_payload(nav))

    async def _video_loop(self) -> None:
        async for frame in self.drone.video():
            t = frame.received_at or self._now()
            self._latest_frame = frame.image
            self.rates["video"].tick(t)
            meta = frame_meta(self.core, frame.frame_number, t, self.settings.ekf.video_latency_s)
            try:
                self.worker.submit(frame.image, meta)
            except ValueError as error:
                self._event("safety", "VIDEO", "REJECTED", str(error))
            if self.recorder is not None and self.recorder.wants_frame(t) and not self._frame_encoding:
                self._frame_encoding = True
                asyncio.create_task(self._record_frame(frame.image, t))
            if not self.worker.alive and t - self._raw_jpeg_t >= 1.0 / max(self.settings.daemon.raw_jpeg_hz, 1e-6):
                # Vision is down: the console still sees the raw camera.
                self._raw_jpeg_t = t
                ok, jpeg = cv2.imencode(".jpg", frame.image, [cv2.IMWRITE_JPEG_QUALITY, self.settings.daemon.vision_worker.jpeg_quality])
                if ok:
                    self._jpeg.publish(jpeg.tobytes())

    async def _record_frame(self, image: np.ndarray, t: float) -> None:
        """JPEG-encode off the loop (cv2 releases the GIL), then hand to the recorder."""
        try:
            quality = self.settings.recorder.jpeg_quality
            ok, jpeg = await asyncio.to_thread(cv2.imencode, ".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
            if ok and self.recorder is not None:
                self.recorder.record_frame(t, jpeg.tobytes())
        finally:
            self._frame_encoding = False

    async def _vision_loop(self) -> None:
        async for event in self.worker.events():
            if isinstance(event, VisionOutput):
                self.rates["vision"].tick(event.done_t)
                if event.jpeg is not None:
                    self._jpeg.publish(event.jpeg)
                if event.result is not None:
                    self._vision_result = event.result
                    self._vision_t = event.meta.capture_t
                    try:
                        self.core.on_vision(event.result, event.done_t)
                    except Exception as error:  # a malformed result is dropped, vision carries on
                        self._input_error("vision", error)
                if self.recorder is not None:
                    self.recorder.record(rec.VISION_TOPIC, event.meta.capture_t, vision_payload(event))
            elif isinstance(event, WorkerDied):
                self._event("safety", "VISION_OK", "VISION_DOWN", f"vision worker died (exit code {event.exitcode}); restarting, dead reckoning meanwhile")
            elif isinstance(event, WorkerStarted):
                self._event("safety", "VISION_DOWN", "VISION_OK", f"vision worker running (pid {event.pid})")

    async def _control_loop(self) -> None:
        period = 1.0 / self.settings.control.rate_hz
        next_t = self._now()
        while True:
            t = self._now()
            self.rates["control"].tick(t)
            if self._last_tick_t is not None:
                self.control_gap_max_s = max(self.control_gap_max_s, t - self._last_tick_t)
            self._last_tick_t = t
            if self.gamepad is not None and self.gamepad.connected:
                s = self.gamepad.sticks
                self.core.manual_sticks(s.x, s.y, s.z, s.yaw, t)  # fed every tick: silence means "pad gone"
            actions = self.core.tick(t)
            await self._apply(actions, t)
            self._collect_core_transitions()
            if self.recorder is not None:
                self._record_estimates(t)
            next_t += period
            delay = next_t - self._now()
            if delay < -period:  # fell behind (e.g. a GC pause): don't try to catch up in a burst
                next_t = self._now()
                delay = 0.0
            self._wake.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), max(delay, 0.0))

    async def _apply(self, actions: Actions, t: float) -> None:
        drone = self.drone
        try:
            if actions.emergency:
                await drone.emergency()
                self.emergency_sent_at = self._now()
                self._record_command(t, "emergency", actions)
                return
            if actions.takeoff:
                # Leaving an emergency takes a navdata round trip or two: never inside a control tick.
                if self._takeoff_task is None or self._takeoff_task.done():
                    self._takeoff_task = asyncio.create_task(self._driver_takeoff(), name="daemon-takeoff")
                self._record_command(t, "takeoff", actions)
            if actions.land:
                await drone.land()
                self._record_command(t, "land", actions)
            if actions.move is not None:
                m = actions.move
                drone.move(m.roll, m.pitch, m.gaz, m.yaw)
                current = ("move", round(m.roll, 3), round(m.pitch, 3), round(m.gaz, 3), round(m.yaw, 3))
            else:
                drone.hover()
                current = ("hover",)
            if current != self._last_move:
                self._last_move = current
                self._record_command(t, current[0], actions)
        except DriverError as error:
            self.command_errors += 1
            self._event("safety", "COMMAND", "FAILED", f"driver refused a command: {error}")

    async def _driver_takeoff(self) -> None:
        try:
            nav = self.drone.latest
            if nav is not None and DroneState.EMERGENCY in nav.state:
                await self.drone.reset_emergency()  # the driver makes the rising edge itself
                await self.drone.wait_for(lambda n: DroneState.EMERGENCY not in n.state, 2.0)
            await self.drone.takeoff()
        except DriverError as error:
            self.command_errors += 1
            self._event("safety", "TAKEOFF", "FAILED", f"take-off failed: {error}")

    async def _link_loop(self) -> None:
        async for event in self.drone.link_events():
            if isinstance(event, LinkLost):
                self._event("safety", "LINK_OK", "LINK_LOST", f"no navdata for {event.silent_for_s:.2f} s")
            elif isinstance(event, LinkRestored):
                self._event("safety", "LINK_LOST", "LINK_OK", f"navdata back after {event.outage_s:.2f} s")

    async def _gamepad_loop(self) -> None:
        async for event in self.gamepad.events():
            t = self._now()
            if isinstance(event, ButtonPressed):
                await self._on_button(event.action)
            elif isinstance(event, PadConnected):
                self._event("mode", "NO_PAD", "PAD", f"gamepad connected: {event.name}")
            elif isinstance(event, PadLost):
                # Dead-man: the control loop stops feeding sticks, so MANUAL hovers.
                self._event("safety", "PAD", "NO_PAD", f"gamepad lost: {event.name}; sticks released")
            elif isinstance(event, SticksMoved) and self.recorder is not None:
                self.recorder.record(rec.COMMAND_TOPIC, t, {"command": "sticks", "x": event.sticks.x, "y": event.sticks.y, "z": event.sticks.z, "yaw": event.sticks.yaw})

    async def _on_button(self, action: GamepadAction) -> None:
        try:
            if action is GamepadAction.EMERGENCY:
                await self.emergency()
            elif action is GamepadAction.TAKEOFF:
                await self.takeoff()
            elif action is GamepadAction.LAND:
                await self.land()
            elif action is GamepadAction.AUTOLAND:
                await self.start_landing(LandingRequest(planner=self.settings.gamepad.autoland_planner))
            elif action is GamepadAction.TOGGLE_MODE:
                await self.set_mode(Mode.SETPOINT if self.core.mode is Mode.MANUAL else Mode.MANUAL)
        except CommandRejected as error:
            self._event("mode", "GAMEPAD", "REJECTED", f"{action.value}: {error.reason}")

    async def _truth_loop(self, port: int) -> None:
        """Simulator ground truth for the overlay and the recording; never reaches FlightCore."""
        while True:
            try:
                reader, writer = await asyncio.open_connection(self.target.host, port)
            except OSError:
                await asyncio.sleep(0.5)
                continue
            try:
                while line := await reader.readline():
                    try:
                        truth = json.loads(line)
                    except ValueError:
                        continue
                    if isinstance(truth, dict):
                        truth["received_t"] = self._now()
                        self._truth = truth
                        if self.recorder is not None:
                            self.recorder.record(rec.TRUTH_TOPIC, truth["received_t"], truth)
            finally:
                writer.close()
                with contextlib.suppress(Exception):
                    await writer.wait_closed()
            await asyncio.sleep(0.5)

    async def _telemetry_loop(self) -> None:
        period = 1.0 / self.settings.daemon.snapshot_hz
        next_t = self._now()
        while True:
            self.rates["telemetry"].tick(self._now())
            self._telemetry.publish(self.snapshot())
            next_t += period  # absolute schedule: the rate does not sag by the work per snapshot
            delay = next_t - self._now()
            if delay < -period:
                next_t, delay = self._now(), 0.0
            await asyncio.sleep(max(delay, 0.0))

    # ------------------------------------------------------------------ bookkeeping

    def _input_error(self, source: str, error: Exception) -> None:
        """Count a rejected input; log the first of each kind and then every 100th, not every one."""
        count = self.input_errors.get(source, 0) + 1
        self.input_errors[source] = count
        if count == 1 or count % 100 == 0:
            self._event("safety", source.upper(), "INPUT_REJECTED", f"{source} input #{count} rejected: {type(error).__name__}: {error}")

    def _event(self, kind: str, source: str, target: str, reason: str) -> None:
        transition = Transition(t=self._now(), kind=kind if kind in ("mode", "planner", "safety") else "safety", source=source, target=target, reason=reason)
        self._events.append(transition)
        log.info("%s: %s → %s (%s)", kind, source, target, reason)
        if self.recorder is not None:
            self.recorder.record(rec.EVENT_TOPIC, transition.t, transition)

    def _collect_core_transitions(self) -> None:
        transitions = self.core.transitions
        for tr in transitions[self._core_seen :]:
            log.info("%s: %s → %s (%s)", tr.kind, tr.from_state, tr.to_state, tr.reason)
            if self.recorder is not None:
                self.recorder.record(rec.TRANSITION_TOPIC, tr.t, tr.as_dict())
        self._core_seen = len(transitions)

    def _record_command(self, t: float, command: str, actions: Actions) -> None:
        if self.recorder is None:
            return
        payload: dict[str, Any] = {"command": command, "mode": self.core.mode.value, "reasons": list(actions.reasons)}
        if actions.move is not None:
            payload["move"] = actions.move
        self.recorder.record(rec.COMMAND_TOPIC, t, payload)

    def _record_estimates(self, t: float) -> None:
        fused = self.core.fused_estimate(t)
        if fused is not None:
            self.recorder.record(rec.FUSED_TOPIC, t, fused.as_dict())
        baseline = self.core.baseline_estimate(t)
        if baseline is not None:
            self.recorder.record(rec.BASELINE_TOPIC, t, baseline.as_dict())

    # ------------------------------------------------------------------ FlightDaemonApi

    def transition_log(self) -> list[Transition]:
        """Every mode, planner and safety transition of this flight so far, oldest first."""
        core = [Transition(t=tr.t, kind=tr.kind, source=tr.from_state, target=tr.to_state, reason=tr.reason) for tr in self.core.transitions]
        return sorted(core + list(self._events), key=lambda tr: tr.t)

    def snapshot(self) -> StateSnapshot:
        t = self._now()
        core = self.core.snapshot(t)
        nav = self._nav
        transitions = sorted(
            [Transition(t=tr.t, kind=tr.kind, source=tr.from_state, target=tr.to_state, reason=tr.reason) for tr in core.transitions[-self.settings.daemon.transitions_kept :]] + list(self._events),
            key=lambda tr: tr.t,
        )[-self.settings.daemon.transitions_kept :]
        navdata = navdata_view(nav) if nav is not None else None
        warnings = list(core.warnings)
        worker = self.worker
        if worker is not None and not worker.alive:
            warnings.append("vision worker down: dead reckoning")
        sp = core.setpoint
        return StateSnapshot(
            t=t,
            wall_time=time.time(),
            mode=core.mode,
            phase=core.phase,
            transitions=transitions,
            flying=core.flying,
            link=LinkStatus(
                connected=bool(self.drone is not None and self.drone.link_up),
                target=self.target.host,
                simulated=self.target.simulated,
                navdata_age_s=core.navdata_age_s,
                navdata_hz=self.rates["navdata"].rate(t),
                video_fps=self.rates["video"].rate(t),
                packets_rejected=sum(self.drone.stats.navdata_dropped.values()) if self.drone is not None else 0,
            ),
            navdata=navdata,
            battery_percent=core.battery_percent,
            attitude_deg=[navdata.roll_deg, navdata.pitch_deg, navdata.yaw_deg] if navdata is not None else None,
            altitude_m=navdata.altitude_m if navdata is not None else None,
            setpoint=SetPoint(x=sp.position[0], y=sp.position[1], z=sp.position[2], yaw_deg=math.degrees(sp.yaw)) if sp is not None else None,
            fused=fused_view(core.fused, "ekf", t),
            baseline=fused_view(core.baseline, "median_mean", t),
            vision={name: pose_view(est, name, t) for name, est in core.vision.items()},
            truth=truth_view(self._truth, t) if self._truth is not None else None,
            gamepad=GamepadStatus(
                connected=bool(self.gamepad is not None and self.gamepad.connected),
                name=self.gamepad.name if self.gamepad is not None else None,
                sticks=list(_sticks(self.gamepad)),
            ),
            recording=RecordingStatus(
                active=bool(self.recorder is not None and self.recorder.active),
                path=str(self.recorder.path) if self.recorder is not None and self.recorder.path else None,
                messages=self.recorder.messages if self.recorder is not None else 0,
                bytes=self.recorder.bytes if self.recorder is not None else 0,
            ),
            vision_worker=VisionWorkerStatus(
                alive=bool(worker is not None and worker.alive),
                pid=worker.pid if worker is not None else None,
                restarts=worker.restarts if worker is not None else 0,
                pipeline=f"{self._vision_pipeline}/{self._vision_profile}",
                fps=worker.fps(t) if worker is not None else 0.0,
                latency_ms=worker.last_latency_s * 1000.0 if worker is not None and worker.last_latency_s is not None else None,
                frames_skipped=worker.frames_skipped if worker is not None else 0,
            ),
            rates=Rates(
                control_hz=self.rates["control"].rate(t),
                telemetry_hz=self.rates["telemetry"].rate(t),
                estimate_hz=self.rates["control"].rate(t),
                video_fps=self.rates["video"].rate(t),
                vision_fps=self.rates["vision"].rate(t),
            ),
            warnings=warnings,
        )

    async def telemetry(self) -> AsyncIterator[StateSnapshot]:
        async for snapshot in self._telemetry.updates():
            yield snapshot

    async def video_jpeg(self) -> AsyncIterator[bytes]:
        async for jpeg in self._jpeg.updates():
            yield jpeg

    async def takeoff(self) -> None:
        self.core.takeoff(self._now())
        self._wake.set()

    async def land(self) -> None:
        self.core.land(self._now())
        self._wake.set()

    async def start_landing(self, request: LandingRequest) -> None:
        if not self.core.flying:
            raise CommandRejected("not flying: take off first")
        self.core.start_landing(request.planner, self._now())
        self._wake.set()

    async def abort_landing(self) -> None:
        self.core.abort_landing(self._now())
        self._wake.set()

    async def emergency(self) -> None:
        """Straight to the wire: no tick, no queue, no vision in between."""
        t = self._now()
        actions = self.core.emergency(t)
        await self.drone.emergency()
        self.emergency_sent_at = self._now()
        self._record_command(t, "emergency", actions)

    async def set_setpoint(self, setpoint: SetPoint) -> None:
        self.core.set_setpoint((setpoint.x, setpoint.y, setpoint.z), math.radians(setpoint.yaw_deg), self._now())
        self._wake.set()

    async def set_mode(self, mode: Mode) -> None:
        if mode is Mode.EMERGENCY:
            await self.emergency()
            return
        if mode is Mode.EXTERNAL:
            raise CommandRejected("EXTERNAL mode starts with an external controller's first velocity command")
        self.core.set_mode(mode, self._now())
        self._wake.set()

    def vision_config(self) -> VisionConfig:
        return VisionConfig(
            pipeline=self._vision_pipeline,
            profile=self._vision_profile,
            pipelines=list(PIPELINES),
            profiles=sorted(self.settings.vision.hsv_profiles),
        )

    async def set_vision_config(self, update: VisionProfileUpdate) -> VisionConfig:
        pipeline = update.pipeline or self._vision_pipeline
        profile = update.profile or self._vision_profile
        if pipeline not in PIPELINES:
            raise CommandRejected(f"unknown pipeline {pipeline!r}; available: {', '.join(PIPELINES)}")
        if profile not in self.settings.vision.hsv_profiles:
            raise CommandRejected(f"unknown colour profile {profile!r}; available: {', '.join(sorted(self.settings.vision.hsv_profiles))}")
        if (pipeline, profile) != (self._vision_pipeline, self._vision_profile):
            self._vision_pipeline, self._vision_profile = pipeline, profile
            await self._restart_worker(pipeline_factory(self.settings, pipeline, profile), pipeline)
            self._event("mode", "VISION", "VISION", f"vision switched to {pipeline}/{profile}")
        return self.vision_config()

    async def _restart_worker(self, factory: PipelineFactory, name: str) -> None:
        """A new pipeline means a new worker; the control loop flies on dead reckoning meanwhile."""
        old = self.worker
        new = VisionWorker(factory, self.settings.daemon.vision_worker, name)
        await new.start(wait_ready=False)
        self.worker = new
        for task in self._tasks:
            if task.get_name() == "daemon-vision":
                task.cancel()
        self._tasks = [t for t in self._tasks if t.get_name() != "daemon-vision"]
        self._spawn(self._vision_loop, "vision")
        await old.close()

    async def external_velocity(self, command: VelocityCommand) -> None:
        self.core.external_velocity(command.vx, command.vy, command.vz, math.radians(command.yaw_rate_deg_s), command.hold_s, self._now())
        if self.recorder is not None:
            self.recorder.record(rec.COMMAND_TOPIC, self._now(), {"command": "external_velocity", **command.model_dump()})

    def latest_frame(self) -> np.ndarray | None:
        """A copy of the newest raw BGR camera picture (None before the first): the console's Capture and live masks.

        A copy, so whatever the caller does with it never reaches the picture
        the vision worker and the recorder were handed.
        """
        frame = self._latest_frame
        return None if frame is None else frame.copy()

    def recording_path(self) -> Path | None:
        return self.recorder.path if self.recorder is not None else None


# ---------------------------------------------------------------------- views


def frame_meta(core: FlightCore, frame_number: int, received_t: float, video_latency_s: float) -> FrameMeta:
    """The vision job for a frame received at ``received_t``: tilt compensation needs the attitude at *capture*,
    ``video_latency_s`` earlier, not the attitude when the frame arrived (the drone may have rolled meanwhile)."""
    attitude = core.attitude_at(received_t - video_latency_s)
    roll, pitch = attitude if attitude is not None else (0.0, 0.0)  # no navdata yet: level, as the pipeline assumes
    return FrameMeta(frame_number, received_t, roll, pitch)


def _sticks(gamepad: Gamepad | None) -> tuple[float, float, float, float]:
    if gamepad is None:
        return (0.0, 0.0, 0.0, 0.0)
    s = gamepad.sticks
    return (s.x, s.y, s.z, s.yaw)


def _ctrl_name(value: Any) -> str:
    try:
        return CtrlState(value).name
    except (ValueError, TypeError):
        return "UNKNOWN" if value is None else str(value)


def navdata_view(nav: Navdata) -> NavdataView:
    f = nav.flu
    return NavdataView(
        t=nav.received_at,
        sequence=nav.sequence,
        ctrl_state=_ctrl_name(nav.ctrl_state),
        flying=DroneState.FLYING in nav.state,
        emergency=DroneState.EMERGENCY in nav.state,
        battery_percent=float(nav.battery_percent or 0.0),
        battery_low=DroneState.BATTERY_LOW in nav.state,
        roll_deg=math.degrees(f.roll) if f else 0.0,
        pitch_deg=math.degrees(f.pitch) if f else 0.0,
        yaw_deg=math.degrees(f.yaw) if f else 0.0,
        altitude_m=f.altitude if f else 0.0,
        velocity=[f.vx, f.vy, f.vz] if f else [0.0, 0.0, 0.0],
    )


def navdata_payload(nav: Navdata) -> dict:
    f = nav.flu
    return {
        "t": nav.received_at,
        "sequence": nav.sequence,
        "state": int(nav.state),
        "ctrl_state": _ctrl_name(nav.ctrl_state),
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


def _finite_or(value: float, default: float = 0.0) -> float:
    return float(value) if math.isfinite(value) else default


def _std_view(cov: np.ndarray) -> list[float]:
    diag = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return [float(diag[0]), float(diag[1]), float(diag[2]), math.degrees(float(diag[3]))]


def fused_view(estimate: FusedEstimate | None, source: str, now: float) -> PoseView | None:
    if estimate is None:
        return None
    cov = np.asarray(estimate.covariance, dtype=float)[np.ix_(_FUSED_INDICES, _FUSED_INDICES)]
    return PoseView(
        t=estimate.t,
        x=float(estimate.position[0]),
        y=float(estimate.position[1]),
        z=float(estimate.position[2]),
        yaw_deg=math.degrees(estimate.yaw),
        covariance=cov.tolist(),
        std=_std_view(cov),
        source=f"{source}:{estimate.source.value}",
        age_s=max(0.0, now - estimate.t),
    )


def pose_view(estimate: PoseEstimate, source: str, now: float) -> PoseView:
    """A vision estimate for the console; an ambiguous or yaw-free one keeps x, y null and says which it is."""
    cov = np.asarray(estimate.covariance, dtype=float)
    full = estimate.kind == "pose"
    return PoseView(
        t=estimate.timestamp,
        x=estimate.x,
        y=estimate.y,
        z=estimate.z,
        yaw_deg=None if estimate.yaw is None else math.degrees(estimate.yaw),
        covariance=cov.tolist() if full and np.all(np.isfinite(cov)) else None,
        std=_std_view(cov) if full and np.all(np.isfinite(cov)) else None,
        source=source,
        age_s=max(0.0, now - estimate.timestamp),
        kind=estimate.kind,
        hypotheses_yaw_deg=[math.degrees(h.yaw) for h in estimate.hypotheses if h.yaw is not None],
    )


def truth_view(truth: dict, now: float) -> PoseView | None:
    """The simulator's ground-truth line (``body_position_l``, ``body_rpy_l``) as a pose; None if malformed."""
    try:
        x, y, z = (float(v) for v in truth["body_position_l"][:3])
        yaw_deg = math.degrees(float(truth["body_rpy_l"][2]))
    except (KeyError, TypeError, ValueError, IndexError):
        return None
    t = float(truth.get("received_t", now))
    return PoseView(t=t, x=x, y=y, z=z, yaw_deg=yaw_deg, source="truth", age_s=max(0.0, now - t))
