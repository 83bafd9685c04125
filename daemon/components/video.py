"""The video stream: every decoded frame to the vision worker's slot, the recording and the tuning panel.

Nothing queues: the worker's slot holds only the newest frame (a slow worker
skips), the recorder takes a frame only when one is due, and the console's
raw picture (while vision is down) is rate-limited.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from daemon.components.rates import RateMeter, SampleWindow
from daemon.components.recording import Recording
from daemon.components.vision import VisionResults
from daemon.core import FlightCore
from daemon.vision_worker import FrameMeta
from drivers.ardrone2.drone import Drone


def frame_meta(core: FlightCore, frame_number: int, received_t: float, video_latency_s: float) -> FrameMeta:
    """The vision job for a frame received at ``received_t``: tilt compensation needs the attitude at *capture*,
    ``video_latency_s`` earlier, not the attitude when the frame arrived (the drone may have rolled meanwhile)."""
    attitude = core.attitude_at(received_t - video_latency_s)
    roll, pitch = attitude if attitude is not None else (0.0, 0.0)  # no navdata yet: level, as the pipeline assumes
    return FrameMeta(frame_number, received_t, roll, pitch)


class VideoStream:
    """``run`` consumes ``drone.video()``; ``latest_frame`` is the newest raw BGR picture (None before the first),
    ``frames`` the recent decoded frames' numbers."""

    def __init__(self, drone: Drone, core: FlightCore, vision: VisionResults, recording: Recording, meter: RateMeter, video_latency_s: float, window_s: float, now: Callable[[], float]) -> None:
        self._drone = drone
        self._core = core
        self._vision = vision
        self._recording = recording
        self._meter = meter
        self._video_latency_s = video_latency_s
        self._now = now
        self.latest_frame: np.ndarray | None = None
        self.frames = SampleWindow(window_s)

    async def run(self) -> None:
        async for frame in self._drone.video():
            t = frame.received_at or self._now()
            self.latest_frame = frame.image
            self._meter.tick(t)
            self.frames.add(t, frame.frame_number)
            self._vision.submit(frame.image, frame_meta(self._core, frame.frame_number, t, self._video_latency_s))
            self._recording.offer_frame(frame.image, t)
            self._vision.show_raw(frame.image, t)
