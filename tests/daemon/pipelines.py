"""Small real pipelines for exercising the worker's process mechanics (importable by spawned children)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Centroid:
    u: float
    v: float
    pixels: int
    timestamp: float


class CentroidPipeline:
    """Finds the green disc's centroid by HSV threshold: a real, cheap vision step."""

    def __init__(self, busy_s: float = 0.0) -> None:
        self.busy_s = busy_s

    def process(self, image: np.ndarray, attitude: tuple[float, float], timestamp: float) -> Centroid | None:
        if self.busy_s:
            end = time.process_time() + self.busy_s
            while time.process_time() < end:  # saturate the worker's CPU like a heavy pipeline
                pass
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        mask = cv2.inRange(hsv, (50, 100, 40), (70, 255, 255))
        moments = cv2.moments(mask, binaryImage=True)
        if moments["m00"] == 0:
            return None
        return Centroid(moments["m10"] / moments["m00"], moments["m01"] / moments["m00"], int(moments["m00"]), timestamp)

    def annotate(self, image: np.ndarray, result: Centroid | None) -> np.ndarray:
        shown = image.copy()
        if result is not None:
            cv2.circle(shown, (int(result.u), int(result.v)), 5, (0, 0, 255), -1)
        return shown


class ExitOnRedPipeline(CentroidPipeline):
    """Dies like a segfaulting native library would when it sees a red frame."""

    def process(self, image, attitude, timestamp):
        if image[0, 0, 2] > 200 and image[0, 0, 1] < 50:
            os._exit(11)
        return super().process(image, attitude, timestamp)


def make_centroid(busy_s: float = 0.0) -> CentroidPipeline:
    return CentroidPipeline(busy_s)


def make_exit_on_red() -> ExitOnRedPipeline:
    return ExitOnRedPipeline()


def green_disc_frame(u: int, v: int, width: int = 640, height: int = 360) -> np.ndarray:
    image = np.full((height, width, 3), (120, 90, 60), np.uint8)
    cv2.circle(image, (u, v), 30, (0, 160, 0), -1)
    return image
