"""The caption under the console's video (the pipeline's answer, bottom left) is drawn once, on its own box.

It used to be drawn twice, a thick black stroke under a thin white one, which the console's scaling
turned into a second, offset copy. Inside the caption's box every pixel must now be the box colour,
the text colour or an anti-aliased blend of the two: one layer of text on one box, nothing of the
scene and no second stroke of another colour showing through.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.simulator.render import Scene
from estimation.annotate import CAPTION_BOX, WHITE, annotate
from estimation.frames import body_to_pad
from estimation.pipeline import build_pipeline


def _off_the_box_to_white_segment(pixels: np.ndarray) -> np.ndarray:
    """Per pixel, the distance (in BGR units) from the straight line between the box colour and white."""
    a, b = np.array(CAPTION_BOX, float), np.array(WHITE, float)
    t = np.clip((pixels - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return np.linalg.norm(pixels - (a + t[..., None] * (b - a)), axis=-1)


@pytest.mark.parametrize("position, seen", [((0.05, -0.03, 1.0), True), ((4.0, 0.0, 1.0), False)], ids=["pad", "no-pad"])
def test_caption_is_one_layer_of_text_on_one_box(settings, position, seen):
    camera = settings.camera("sim")
    image = Scene.build(settings.pad).render(camera, np.array(position), body_to_pad(0.0, 0.0, math.radians(15)), rng=np.random.default_rng(3))
    pipeline = build_pipeline("default", settings.vision, settings.pad, camera)
    result = pipeline.process(image, (0.0, 0.0), 1.0)
    assert (result.estimate is not None) == seen, result.note
    drawn = annotate(image, result).astype(float)
    # The caption is drawn last, over whatever features lie there: its box is the box colour's extent.
    corner = drawn[-40:, : drawn.shape[1] // 2]
    ys, xs = np.nonzero(np.all(corner == CAPTION_BOX, axis=2))
    assert len(ys) > 500, "no caption box at the bottom left"
    box = corner[ys.min(): ys.max() + 1, xs.min(): xs.max() + 1]
    off = _off_the_box_to_white_segment(box)
    # JPEG is not involved here: 2 units of rounding in an anti-aliased blend is all there may be.
    assert off.max() <= 2.0, f"{int((off > 2.0).sum())} caption pixels are neither box, text nor a blend of them"
    text = np.all(box > 200, axis=2)
    assert text.sum() > 100, "the caption box holds no text"
    rows = np.flatnonzero(text.any(axis=1))
    assert rows.max() - rows.min() < 16, "more than one line of text in the caption"
