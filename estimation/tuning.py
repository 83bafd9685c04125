"""Colour tuning: suggest HSV thresholds for the day's light from one click on the green disc.

The thesis found its thresholds "by trial and error" and failed outdoors,
where haze and glare wash the colours out. Here a person clicks the green
disc once (or passes ``--click X,Y``) and the thresholds come from the
pixels themselves:

1. flood-fill from the click over pixels close to the clicked colour → the
   green disc (its ring and H are holes in it);
2. the convex hull of that region is the pad's outline (an ellipse under
   perspective); the pad's own geometry says where inside it the H and the
   ring lie (normalised radius), so the non-green pixels near the centre
   are white and those in the ring's band are orange — no guessing which
   cluster is which;
3. each colour's box is a robust spread (percentiles) of its pixels plus a
   margin, hue taken on the circle.

Everything is pure: an image and a click in, an :class:`HsvProfile` and
the masks out. The margins are :class:`TuningSettings` (``[tuning]``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from estimation.geometry import PadGeometry
from estimation.hsv import HsvProfile, HsvRange, segment, segment_all, to_hsv


class TuningSettings(BaseModel):
    """``[tuning]``: how a suggestion turns pixel statistics into HSV boxes."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    flood_step: float = Field(gt=0, le=64, description="largest colour step between neighbouring pixels of the disc, 8-bit BGR units")
    flood_tolerance: float = Field(gt=0, le=255, description="largest difference from the clicked colour anywhere on the disc, 8-bit BGR")
    flood_fixed_tolerance: float = Field(gt=0, le=128, description="fallback fill: reach from the clicked colour, 8-bit BGR")
    min_disc_px: int = Field(gt=0, description="a flood smaller than this is not the disc: click elsewhere")
    min_colour_px: int = Field(gt=0, description="fewest pixels of orange or white needed to set its box")
    percentile: float = Field(ge=0, lt=20, description="tails cut from each side of a statistic, percent")
    hue_margin_deg: float = Field(ge=0, le=90)
    saturation_margin: float = Field(ge=0, le=50, description="percent")
    value_margin: float = Field(ge=0, le=50, description="percent")


class TuningError(ValueError):
    """The click or the image does not allow a suggestion; the message says what to try."""


@dataclass(frozen=True, slots=True)
class Suggestion:
    """A suggested profile and the evidence behind it (masks are uint8 0/255, image-sized)."""

    profile: HsvProfile
    disc_mask: np.ndarray  # the flood-filled green region
    pad_mask: np.ndarray  # its convex hull: the pad's outline
    samples: dict[str, int]  # pixels each colour's box was computed from


def _hsv_units(hsv8: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """OpenCV 8-bit HSV pixels (N×3) → H in degrees, S and V in percent."""
    hsv = hsv8.reshape(-1, 3).astype(np.float64)
    return hsv[:, 0] * 2.0, hsv[:, 1] / 2.55, hsv[:, 2] / 2.55


def _hue_interval(hue_deg: np.ndarray, tail: float, margin: float) -> tuple[float, float]:
    """Shortest interval on the circle holding all but ``tail`` percent each side, widened by ``margin``."""
    mean = float(np.degrees(np.arctan2(np.sin(np.radians(hue_deg)).mean(), np.cos(np.radians(hue_deg)).mean()))) % 360.0
    offsets = ((hue_deg - mean + 180.0) % 360.0) - 180.0
    lo, hi = np.percentile(offsets, [tail, 100.0 - tail])
    lo, hi = lo - margin, hi + margin
    if hi - lo >= 359.0:
        return (0.0, 360.0)
    return (round(float((mean + lo) % 360.0), 1), round(float((mean + hi) % 360.0), 1))


def _linear_interval(values: np.ndarray, tail: float, margin: float) -> tuple[float, float]:
    lo, hi = np.percentile(values, [tail, 100.0 - tail])
    return (round(float(max(0.0, lo - margin)), 1), round(float(min(100.0, hi + margin)), 1))


def colour_range(hsv8_pixels: np.ndarray, settings: TuningSettings, any_hue: bool = False) -> HsvRange:
    """An HSV box around pixels of one colour (``any_hue`` for white, whose hue is noise)."""
    h, s, v = _hsv_units(hsv8_pixels)
    hue = (0.0, 360.0) if any_hue else _hue_interval(h, settings.percentile, settings.hue_margin_deg)
    sat = _linear_interval(s, settings.percentile, settings.saturation_margin)
    val = _linear_interval(v, settings.percentile, settings.value_margin)
    if any_hue:
        sat = (0.0, sat[1])  # white is never "too unsaturated"
        val = (val[0], 100.0)  # nor too bright
    return HsvRange(h=hue, s=sat, v=val)


def flood_disc(image_bgr: np.ndarray, click: tuple[int, int], step: float, tolerance: float) -> np.ndarray:
    """The connected region grown from the click through small neighbour-to-neighbour steps (uint8 0/255);
    ``step`` 0 grows it over every connected pixel within ``tolerance`` of the clicked colour instead.

    A floating range follows the smooth shading of glare or a low sun across
    the disc yet stops at the sharp step to the ring, the H or the deck;
    ``tolerance`` bounds the total drift from the clicked colour so a soft
    edge cannot lead the fill far away.
    """
    h, w = image_bgr.shape[:2]
    x, y = click
    if not (0 <= x < w and 0 <= y < h):
        raise TuningError(f"click ({x}, {y}) lies outside the {w}×{h} image")
    smooth = cv2.medianBlur(image_bgr, 5)  # sensor noise would stop the fill at single pixels
    seed = smooth[y, x].astype(np.int16)
    near = np.all(np.abs(smooth.astype(np.int16) - seed) <= tolerance, axis=2)
    mask = np.zeros((h + 2, w + 2), np.uint8)
    mask[1:-1, 1:-1][~near] = 1  # the fill never enters pixels too far from the clicked colour
    flags = 8 | cv2.FLOODFILL_MASK_ONLY | (255 << 8)
    if step > 0:
        # In a dark picture every step shrinks with the light: scale the step with the clicked colour's brightness.
        step = float(np.clip(step * float(seed.max()) / 128.0, 2.0, step))
        cv2.floodFill(smooth, mask, (int(x), int(y)), (0, 0, 0), (step,) * 3, (step,) * 3, flags)
    else:  # fixed range: every pixel within ``tolerance`` of the clicked colour, connected to it
        cv2.floodFill(smooth, mask, (int(x), int(y)), (0, 0, 0), (tolerance,) * 3, (tolerance,) * 3, flags | cv2.FLOODFILL_FIXED_RANGE)
    region = np.where(mask[1:-1, 1:-1] == 255, 255, 0).astype(np.uint8)
    return cv2.morphologyEx(region, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))


def _normalised_radius(shape: tuple[int, int], hull: np.ndarray) -> np.ndarray:
    """Each pixel's radius relative to the ellipse fitted to the pad outline (1 on the outline)."""
    (cx, cy), (major, minor), angle = cv2.fitEllipse(hull.astype(np.float32))
    ys, xs = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
    t = np.radians(angle)
    dx, dy = xs - cx, ys - cy
    u = dx * np.cos(t) + dy * np.sin(t)
    v = -dx * np.sin(t) + dy * np.cos(t)
    return np.sqrt((u / (major / 2.0)) ** 2 + (v / (minor / 2.0)) ** 2)


def _disc_outline(disc: np.ndarray, click: tuple[int, int], settings: TuningSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check that a filled region is the pad's green disc; return it, its convex outline (the pad) as a mask
    and as hull points."""
    area = int(np.count_nonzero(disc))
    if area < settings.min_disc_px:
        raise TuningError(
            f"the click at {click} reached only {area} pixel(s) of similar colour (need {settings.min_disc_px}): "
            "click on the green disc, between the ring and its edge, or come closer")
    contours, _ = cv2.findContours(disc, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    contour = max(contours, key=cv2.contourArea)
    hull = cv2.convexHull(contour)
    if len(hull) < 5:
        raise TuningError("the clicked region has no usable outline; click on the green disc")
    height, width = disc.shape
    x, y, w, h = cv2.boundingRect(contour)
    if x <= 0 or y <= 0 or x + w >= width or y + h >= height:
        raise TuningError("the clicked region reaches the image border: click on the pad's green disc, "
                          "in a picture where the whole pad is in view")
    pad_mask = np.zeros_like(disc)
    cv2.fillConvexPoly(pad_mask, hull, 255)
    ellipse_mask = np.zeros_like(disc)
    cv2.ellipse(ellipse_mask, cv2.fitEllipse(hull.astype(np.float32)), 255, -1)
    overlap = np.count_nonzero(pad_mask & ellipse_mask) / max(1, np.count_nonzero(pad_mask | ellipse_mask))
    if overlap < 0.9:
        raise TuningError(f"the clicked region is not round (it matches an ellipse by {100 * overlap:.0f} %): "
                          "click on the pad's green disc")
    if np.count_nonzero(disc) > 0.95 * np.count_nonzero(pad_mask):
        raise TuningError("the clicked region has no ring or H inside it: is this the pad's green disc? "
                          "Click on the disc itself, not on the deck or the sea")
    return disc, pad_mask, hull


def suggest_profile(
    image_bgr: np.ndarray,
    click: tuple[int, int],
    pad: PadGeometry,
    settings: TuningSettings,
    fallback: HsvProfile | None = None,
) -> Suggestion:
    """Thresholds for green, orange and white from a click on the green disc.

    When too few orange or white pixels are visible (far away, or the pad
    partly out of view), that colour keeps ``fallback``'s box; without a
    fallback that is an error.
    """
    # A floating fill follows shading (glare, a low sun) but can leak over a soft, low-contrast edge
    # (haze, JPEG); a fixed range around the clicked colour cannot leak but stops at shading. The
    # first that outlines a plausible disc wins.
    attempts = (lambda: flood_disc(image_bgr, click, settings.flood_step, settings.flood_tolerance),
                lambda: flood_disc(image_bgr, click, 0.0, settings.flood_fixed_tolerance))
    first_error: TuningError | None = None
    for attempt in attempts:
        try:
            disc, pad_mask, hull = _disc_outline(attempt(), click, settings)
            break
        except TuningError as error:
            first_error = first_error or error
    else:
        assert first_error is not None
        raise first_error
    height, width = disc.shape
    hsv = to_hsv(image_bgr)
    core = np.ones((3, 3), np.uint8)
    green_core = cv2.erode(disc, core, iterations=2)
    if np.count_nonzero(green_core) < settings.min_colour_px:
        raise TuningError("the clicked region is too thin to sample; click on a wider part of the green disc")
    green = colour_range(hsv[green_core > 0], settings)
    # The ring cuts the disc in two: the green inside it is found by colour, not by the flood.
    green_like = cv2.bitwise_or(disc, cv2.bitwise_and(segment(hsv, green), pad_mask))
    # Mixed pixels along every colour boundary would widen the boxes: keep clear of them.
    not_green = cv2.bitwise_and(pad_mask, cv2.bitwise_not(cv2.dilate(green_like, core, iterations=1)))
    radius = _normalised_radius((height, width), hull.reshape(-1, 2))
    r = pad.disc_radius
    h_extent = float(np.max(np.hypot(pad.h_outer_corners[:, 0], pad.h_outer_corners[:, 1]))) / r
    ring_in = (pad.ring_radius - pad.ring_width / 2.0) / r
    ring_out = max(pad.arrow_distance, pad.ring_radius + pad.ring_width / 2.0) / r
    ring_core = (radius >= (pad.ring_radius - 0.25 * pad.ring_width) / r) & (radius <= (pad.ring_radius + 0.25 * pad.ring_width) / r)
    ring_seen = float(np.count_nonzero(ring_core & (not_green > 0))) / max(1, int(np.count_nonzero(ring_core)))
    if ring_seen < 0.5:
        # Clicked inside the ring (the inner green is a disc too) or on another green object.
        raise TuningError("no orange ring where the pad's ring should be: click on the green between the "
                          "orange ring and the disc's edge")
    white_zone = (not_green > 0) & (radius <= h_extent * 1.1)
    orange_zone = (not_green > 0) & (radius >= ring_in * 0.92) & (radius <= ring_out * 1.05)

    samples = {"green": int(np.count_nonzero(green_core))}
    ranges: dict[str, HsvRange] = {"green": green}
    for name, zone, any_hue in (("orange", orange_zone, False), ("white", white_zone, True)):
        count = int(np.count_nonzero(zone))
        samples[name] = count
        if count >= settings.min_colour_px:
            ranges[name] = colour_range(hsv[zone], settings, any_hue=any_hue)
        elif fallback is not None:
            ranges[name] = getattr(fallback, name)
        else:
            raise TuningError(f"only {count} {name} pixel(s) visible inside the pad (need {settings.min_colour_px}): "
                              "use a picture where the whole pad is in view and at least a metre close")
    return Suggestion(HsvProfile(**ranges), disc, pad_mask, samples)


def masks(image_bgr: np.ndarray, profile: HsvProfile) -> dict[str, np.ndarray]:
    """The three segmentation masks a profile gives on an image (thesis Fig. 4.3), for display."""
    return segment_all(to_hsv(image_bgr), profile)


def profile_table(profile: HsvProfile) -> dict[str, dict[str, list[float]]]:
    """A profile as plain data for ``config.toml`` (``{green = {h = [lo, hi], ...}}``)."""
    return {name: {k: [float(x) for x in getattr(getattr(profile, name), k)] for k in ("h", "s", "v")}
            for name in ("green", "orange", "white")}


@dataclass(frozen=True, slots=True)
class Availability:
    """How many of a set of pictures a profile finds the pad in."""

    profile: str
    detected: int
    total: int

    @property
    def fraction(self) -> float:
        return self.detected / self.total if self.total else 0.0

    def __str__(self) -> str:
        return f"{self.profile}: pad found in {self.detected}/{self.total} ({100.0 * self.fraction:.0f} %)"


def availability(name: str, images: list[np.ndarray], make_pipeline) -> Availability:
    """Run a fresh pipeline per picture (stills share no tracking or learned colours) and count detections.

    ``make_pipeline()`` returns an object with ``process(image) -> VisionResult``.
    """
    detected = 0
    for image in images:
        result = make_pipeline().process(image)
        detected += result.estimate is not None
    return Availability(name, detected, len(images))
