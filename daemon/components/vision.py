"""The vision worker and its results: fixes to the flight core, annotated frames to the console, restarts logged.

The worker (a separate process, :mod:`daemon.vision_worker`) restarts itself
when it dies; this component reports each death and return, feeds every
result to the core stamped with the frame's reception time, and replaces the
worker when the operator switches pipeline or colour profile. While the
worker is down the console still sees the raw camera (``show_raw``).
"""

from __future__ import annotations


from collections.abc import Callable

import cv2
import numpy as np

from daemon import recorder as rec
from daemon.broadcast import Latest
from daemon.components.events import EventLog
from daemon.components.profiles import ProfileRegistry
from daemon.components.rates import RateMeter, SampleWindow
from daemon.components.recording import Recording, vision_payload
from daemon.components.tasks import TaskSupervisor
from daemon.core import FlightCore
from daemon.interface import CommandRejected, VisionConfig, VisionProfileUpdate, VisionWorkerStatus
from daemon.vision_factory import PIPELINES, pipeline_factory
from daemon.vision_worker import FrameMeta, PipelineFactory, VisionOutput, VisionPicture, VisionWorker, WorkerDied, WorkerStarted
from estimation.hsv import HsvProfile
from estimation.vision_types import VisionResult

TASK_NAME = "vision"


class VisionResults:
    """Owns ``worker``; ``run`` is the results loop (supervised as :data:`TASK_NAME`); ``fixes`` holds 1 per recent
    result that found the pad's pose, 0 per one that did not."""

    def __init__(
        self,
        settings,  # noqa: ANN001 - daemon.settings.Settings
        core: FlightCore,
        recording: Recording,
        events: EventLog,
        meter: RateMeter,
        tasks: TaskSupervisor,
        window_s: float,
        *,
        factory: PipelineFactory | None,
        pipeline_name: str | None,
    ) -> None:
        self._settings = settings
        self._core = core
        self._recording = recording
        self._events = events
        self._meter = meter
        self._tasks = tasks
        self.pipeline = settings.vision.pipeline
        self.profile = settings.vision.profile
        self.profiles = ProfileRegistry(settings.vision)
        self._running_boxes = self.profiles.get(self.profile)  # what the worker was built with: a re-saved profile needs a new one
        self._factory = factory or pipeline_factory(settings)
        self._worker_name = pipeline_name or self.pipeline
        self.worker: VisionWorker | None = None
        self.jpeg: Latest[bytes] = Latest()  # the console's picture: annotated by the worker, raw while it is down
        self.last_result: VisionResult | None = None
        self.last_result_t: float | None = None
        self.fixes = SampleWindow(window_s)
        self._raw_jpeg_t = -np.inf
        self.on_fix: Callable[[float, float, float], None] | None = None  # (frame_t, fix_t, worker CPU s): the control loop

    async def start(self) -> None:
        self.worker = VisionWorker(self._factory, self._settings.daemon.vision_worker, self._worker_name)
        await self.worker.start(wait_ready=False)  # spawning + importing OpenCV takes a while; fly meanwhile

    async def close(self) -> None:
        self.jpeg.close()
        if self.worker is not None:
            await self.worker.close()

    def submit(self, image: np.ndarray, meta: FrameMeta) -> None:
        """Into the worker's latest-frame slot; a frame the slot cannot hold is reported, not sent."""
        try:
            self.worker.submit(image, meta)
        except ValueError as error:
            self._events.event("safety", "VIDEO", "REJECTED", str(error))

    def show_raw(self, image: np.ndarray, t: float) -> None:
        """While vision is down the console still sees the camera, at most ``[daemon] raw_jpeg_hz``."""
        if self.worker.alive or t - self._raw_jpeg_t < 1.0 / max(self._settings.daemon.raw_jpeg_hz, 1e-6):
            return
        self._raw_jpeg_t = t
        ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self._settings.daemon.vision_worker.jpeg_quality])
        if ok:
            self.jpeg.publish(jpeg.tobytes())

    async def run(self) -> None:
        async for event in self.worker.events():
            if isinstance(event, VisionOutput):
                self._on_output(event)
            elif isinstance(event, VisionPicture):
                self.jpeg.publish(event.jpeg)
            elif isinstance(event, WorkerDied):
                self._events.event("safety", "VISION_OK", "VISION_DOWN", f"vision worker died (exit code {event.exitcode}); restarting, dead reckoning meanwhile")
            elif isinstance(event, WorkerStarted):
                self._events.event("safety", "VISION_DOWN", "VISION_OK", f"vision worker running (pid {event.pid})")

    def _on_output(self, output: VisionOutput) -> None:
        self._meter.tick(output.done_t)
        self.fixes.add(output.done_t, 1.0 if output.result is not None and output.result.estimate is not None else 0.0)
        if output.result is not None:
            self.last_result = output.result
            self.last_result_t = output.meta.capture_t
            try:
                self._core.on_vision(output.result, output.done_t)
            except Exception as error:  # a malformed result is dropped, vision carries on
                self._events.input_error("vision", error)
            else:
                if output.result.estimate is not None and self.on_fix is not None:
                    self.on_fix(output.meta.capture_t, output.done_t, output.duration_s)
        if self._recording.on:
            self._recording.record(rec.VISION_TOPIC, output.meta.capture_t, vision_payload(output))

    # ------------------------------------------------------------------ pipeline and profile

    def config(self) -> VisionConfig:
        return VisionConfig(pipeline=self.pipeline, profile=self.profile, pipelines=list(PIPELINES), profiles=self.profiles.names())

    def save_profile(self, name: str, profile: HsvProfile) -> VisionConfig:
        """A profile saved in the Tuning tab: selectable from now on (``switch``), validated like the file."""
        self.profiles.save(name, profile)
        self._events.event("mode", "VISION", "VISION", f"colour profile {name!r} saved: selectable now")
        return self.config()

    async def switch(self, update: VisionProfileUpdate) -> VisionConfig:
        """Another pipeline or colour profile (or new boxes under the running profile's name) means a new worker;
        the control loop flies on dead reckoning meanwhile."""
        pipeline = update.pipeline or self.pipeline
        profile = update.profile or self.profile
        if pipeline not in PIPELINES:
            raise CommandRejected(f"unknown pipeline {pipeline!r}; available: {', '.join(PIPELINES)}")
        if profile not in self.profiles:
            raise CommandRejected(f"unknown colour profile {profile!r}; available: {', '.join(self.profiles.names())}")
        boxes = self.profiles.get(profile)
        if (pipeline, profile, boxes) != (self.pipeline, self.profile, self._running_boxes):
            self.pipeline, self.profile, self._running_boxes = pipeline, profile, boxes
            old = self.worker
            factory = pipeline_factory(self._settings, pipeline, profile, vision=self.profiles.vision)
            new = VisionWorker(factory, self._settings.daemon.vision_worker, pipeline)
            await new.start(wait_ready=False)
            self.worker = new
            self._tasks.respawn(TASK_NAME)
            await old.close()
            self._events.event("mode", "VISION", "VISION", f"vision switched to {pipeline}/{profile}")
        return self.config()

    def status(self, t: float) -> VisionWorkerStatus:
        worker = self.worker
        return VisionWorkerStatus(
            alive=bool(worker is not None and worker.alive),
            pid=worker.pid if worker is not None else None,
            restarts=worker.restarts if worker is not None else 0,
            pipeline=f"{self.pipeline}/{self.profile}",
            fps=worker.fps(t) if worker is not None else 0.0,
            latency_ms=worker.last_latency_s * 1000.0 if worker is not None and worker.last_latency_s is not None else None,
            frames_skipped=worker.frames_skipped if worker is not None else 0,
        )

    @property
    def down(self) -> bool:
        """The worker is not running (dead, restarting or not started): the console warns of dead reckoning."""
        return self.worker is not None and not self.worker.alive
