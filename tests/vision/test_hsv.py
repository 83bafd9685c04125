"""Thesis Table 4.1 thresholds: conversion to OpenCV's HSV, segmentation, and re-learning."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from estimation.hsv import HsvRange, learn_range, segment, segment_all, to_hsv, to_opencv_bounds, widened


def test_bounds_convert_to_opencv_scale():
    (low, high), = to_opencv_bounds(HsvRange(h=(105, 135), s=(85, 100), v=(15, 60)))
    assert low.tolist() == [52, 217, 38]
    assert high.tolist() == [68, 255, 153]


def test_wrapping_hue_gives_two_boxes():
    boxes = to_opencv_bounds(HsvRange(h=(340, 20), s=(50, 100), v=(50, 100)))
    assert len(boxes) == 2
    image = np.zeros((1, 3, 3), np.uint8)
    image[0, 0] = (0, 0, 255)  # red: hue 0
    image[0, 1] = (0, 255, 0)  # green: hue 120
    image[0, 2] = (40, 0, 255)  # hue ≈ 350
    mask = segment(to_hsv(image), HsvRange(h=(340, 20), s=(50, 100), v=(50, 100)))
    assert mask[0].tolist() == [255, 0, 255]


def test_sim_profile_separates_the_pad_colours(settings):
    colours = settings.pad.colours
    image = np.zeros((1, 3, 3), np.uint8)
    image[0, 0] = colours.green.to_bgr()
    image[0, 1] = colours.orange.to_bgr()
    image[0, 2] = colours.white.to_bgr()
    masks = segment_all(to_hsv(image), settings.vision.hsv_profiles["sim"])
    assert masks["green"][0].tolist() == [255, 0, 0]
    assert masks["orange"][0].tolist() == [0, 255, 0]
    assert masks["white"][0].tolist() == [0, 0, 255]


def test_profiles_of_table_4_1_are_configured(settings):
    profiles = settings.vision.hsv_profiles
    assert set(profiles) >= {"sim", "indoor", "outdoor"}
    assert profiles["outdoor"].green.h == (120, 220)
    assert profiles["indoor"].white.v == (85, 100)


@pytest.mark.parametrize("bad", [dict(h=(0, 400), s=(0, 10), v=(0, 10)), dict(h=(0, 10), s=(50, 10), v=(0, 10)), dict(h=(0, 10), s=(0, 10), v=(0, 120))])
def test_out_of_range_boxes_are_rejected(bad):
    with pytest.raises(ValidationError):
        HsvRange(**bad)


def test_learning_follows_a_darker_green_and_keeps_hue_of_white():
    current = HsvRange(h=(105, 135), s=(85, 100), v=(15, 60))
    dark = np.zeros((1, 200, 3), np.uint8)
    dark[0, :] = (0, 50, 0)  # the same green at half the light
    samples = to_hsv(dark).reshape(-1, 3)
    learned = current
    for _ in range(60):
        learned = learn_range(samples, learned, 0.1, 3.0, (20.0, 20.0, 20.0))
    v_mean = 50 / 255 * 100
    assert learned.v[0] < v_mean < learned.v[1]
    assert learned.v[0] < current.v[0]
    white = HsvRange(h=(0, 360), s=(0, 15), v=(30, 100))
    assert learn_range(samples, white, 0.5, 3.0, (20.0, 20.0, 20.0)).h == (0, 360)


def test_learning_ignores_too_few_samples():
    current = HsvRange(h=(105, 135), s=(85, 100), v=(15, 60))
    assert learn_range(np.zeros((5, 3), np.uint8), current, 0.5, 3.0, (20.0, 20.0, 20.0)) == current


def test_a_box_widens_through_zero_degrees_and_never_past_the_circle():
    """A noisy frame's boxes open with its gain: the orange's hue runs on through 0° (a wrap), the green's stays
    one span, a box that would close the circle spans all of it, and saturation stops at 0 and 100 %."""
    orange = widened(HsvRange(h=(21, 51), s=(85, 100), v=(30, 100)), 25.0, 20.0)
    assert orange.h == (356.0, 76.0) and orange.s == (65.0, 100.0) and orange.v == (30.0, 100.0)
    assert len(to_opencv_bounds(orange)) == 2
    hsv = np.array([[[178, 230, 200], [5, 230, 200], [40, 230, 200], [100, 230, 200]]], np.uint8)  # 356°, 10°, 80°, 200°
    assert (segment(hsv, orange)[0] > 0).tolist() == [True, True, False, False]
    assert widened(HsvRange(h=(105, 135), s=(40, 100), v=(3, 100)), 20.0).h == (85.0, 155.0)
    assert widened(HsvRange(h=(300, 340), s=(0, 100), v=(0, 100)), 20.0).h == (280.0, 360.0)
    assert widened(HsvRange(h=(0, 360), s=(0, 15), v=(30, 100)), 30.0, 20.0) == HsvRange(h=(0, 360), s=(0, 35), v=(30, 100))
    assert widened(HsvRange(h=(340, 20), s=(50, 100), v=(50, 100)), 170.0).h == (0.0, 360.0)
