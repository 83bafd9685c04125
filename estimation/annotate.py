"""Draw what the vision found onto the frame for the console (thesis Fig. 5.1 colours).

Corners method in yellow (corners used, centre, +x_L direction), arrow method
in red (arrowhead and centre), ellipse method in blue (edge points and
centre); the fused estimate of the default pipeline in white. Returns a copy.
"""

from __future__ import annotations

import cv2
import numpy as np

from estimation.vision_types import VisionResult

YELLOW = (0, 255, 255)
RED = (0, 0, 255)
BLUE = (255, 0, 0)
WHITE = (255, 255, 255)
CAPTION_BOX = (48, 32, 20)  # BGR, the console's dark panel colour
CAPTION_FONT = cv2.FONT_HERSHEY_SIMPLEX
CAPTION_SCALE = 0.45
CAPTION_MARGIN = 8  # px from the left and bottom edges


def _pt(p: tuple[float, float] | np.ndarray) -> tuple[int, int]:
    return int(round(float(p[0]) * 16)), int(round(float(p[1]) * 16))  # 4 fractional bits: sub-pixel drawing


def annotate(image_bgr: np.ndarray, result: VisionResult) -> np.ndarray:
    out = image_bgr.copy()
    f = result.features
    shift = 4
    edge = f.edge_points
    if len(edge):
        step = max(1, len(edge) // 240)
        for p in edge[::step]:
            cv2.circle(out, _pt(p), 1 << shift, BLUE, -1, cv2.LINE_AA, shift)
    if f.ellipse_centre is not None:
        cv2.drawMarker(out, tuple(int(round(c)) for c in f.ellipse_centre), BLUE, cv2.MARKER_CROSS, 14, 2)
    if f.arrow_centre is not None:
        cv2.circle(out, _pt(f.arrow_centre), 4 << shift, RED, 2, cv2.LINE_AA, shift)
    if f.arrow_tip is not None:
        cv2.circle(out, _pt(f.arrow_tip), 4 << shift, RED, 2, cv2.LINE_AA, shift)
    for p in f.corner_points:
        cv2.circle(out, _pt(p), 3 << shift, YELLOW, 2, cv2.LINE_AA, shift)
    if f.corners_centre is not None:
        cv2.circle(out, _pt(f.corners_centre), 3 << shift, YELLOW, -1, cv2.LINE_AA, shift)
        if f.corners_axis is not None:
            _arrow(out, f.corners_centre, f.corners_axis, YELLOW)
    if f.fused_centre is not None:
        cv2.drawMarker(out, tuple(int(round(c)) for c in f.fused_centre), WHITE, cv2.MARKER_TILTED_CROSS, 12, 1)
        if f.fused_axis is not None:
            _arrow(out, f.fused_centre, f.fused_axis, WHITE)
    est = result.estimate
    if est is not None:
        text = f"{result.pipeline}: {est.summary()}"
    else:
        text = f"{result.pipeline}: no pad ({result.note})" if result.note else f"{result.pipeline}: no pad"
    caption(out, text)
    return out


def caption(image: np.ndarray, text: str) -> tuple[int, int, int, int]:
    """The pipeline's answer at the bottom left: one line of text, once, on a solid box (readable on any scene).

    A black outline drawn under the text at a wider stroke read as a second, offset copy once the console
    scaled the picture: the box does that job. Returns the box (x0, y0, x1, y1).
    """
    (width, height), baseline = cv2.getTextSize(text, CAPTION_FONT, CAPTION_SCALE, 1)
    x, y = CAPTION_MARGIN, image.shape[0] - CAPTION_MARGIN - baseline
    box = (x - 4, y - height - 4, min(image.shape[1], x + width + 4), min(image.shape[0], y + baseline + 3))
    cv2.rectangle(image, box[:2], (box[2] - 1, box[3] - 1), CAPTION_BOX, -1)
    cv2.putText(image, text, (x, y), CAPTION_FONT, CAPTION_SCALE, WHITE, 1, cv2.LINE_AA)
    return box


def _arrow(image: np.ndarray, start: tuple[float, float], direction: tuple[float, float], colour: tuple[int, int, int]) -> None:
    d = np.asarray(direction, float)
    norm = float(np.hypot(*d))
    if norm < 1e-6:
        return
    length = max(20.0, min(80.0, norm))
    end = np.asarray(start, float) + d / norm * length
    cv2.arrowedLine(image, tuple(int(round(c)) for c in start), tuple(int(round(c)) for c in end), colour, 2, cv2.LINE_AA, 0, 0.25)
