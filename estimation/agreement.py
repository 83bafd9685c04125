"""Agreement before trust: does the whole pad model appear where a pose hypothesis puts it?

A pose fitted to some features (the rim, a few corners) predicts where every
other part of the pad must be. We sample the brightness there — on the centre
lines of the orange ring, the white H and the orange arrow, and on green
between them — and compare each part with the green around it. Against the
dark green, orange and white are bright in any light (a shadow, a colour cast
or dusk scales all of them together), so the comparison is a ratio, not a
colour box. A part narrower than a few pixels, or out of view, is not judged.

The arrow is what tells the H's two half-turns apart: under the right
hypothesis it is bright where predicted, under the other the same place is
green. :func:`half_turn_evidence` says which, or that the frame cannot tell.
Bright is not enough: a tan rope is as bright and as orange as the arrow, so
the arrow must also stand alone, with green all round it but for the ring.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from enum import Enum

import cv2
import numpy as np

from estimation.camera import CameraModel
from estimation.geometry import PadGeometry
from estimation.pose import Similarity, from_level_plane
from estimation.stats import mean, median

_MIN_PART_PX = 3.0  # narrower parts blur into the green: not judged
_BORDER_PX = 2.0
_MIN_VISIBLE = 0.6  # share of the arrow's samples that must be in view to judge it
_MIN_VISIBLE_LONG = 0.3  # the same for the ring and the H, long parts whose every sample sees the same colour
_MIN_VISIBLE_CALIBRATION = 0.15  # the ring's share in view that may still say what orange looks like in this frame's light (4 of its 24 samples)
_ONE_SIDED_FOUND = 0.65  # share of the expected contrast that finds the arrow when its twin's place is not judged (else 0.5)
_BRIGHTER_THAN_ORANGE = 2.5  # beyond this many times the expected contrast it is white or glare (correct arrows ≤ 1.7)
_BLUER_THAN_ORANGE = 0.6  # blue step per brightness step over the green beyond this: white or a pale rope (≈ 1.3), not
                          # orange (≈ 0; correct arrows ≤ 0.51 in every light of the calibration, a rope 0.65–1.35)
_HALO_CLEARANCE_M = 0.03  # the circle round the arrow's place that must be green lies this far beyond the arrow
_HALO_MIN_CLEARANCE_PX = 2.5  # closer than this in the image, blur puts the arrow itself on the circle: not judged
_HALO_RING_MARGIN_M = 0.01  # circle points this near the ring's edges see the ring (which the arrow sits on): skipped


class ArrowSeen(str, Enum):
    FOUND = "found"  # bright where this hypothesis puts the arrow
    ABSENT = "absent"  # in view, resolvable, and green there
    UNSEEN = "unseen"  # out of view or too small to judge
    UNCLEAR = "unclear"  # bright there, but not as the arrow is: far brighter, blue, or part of a line across it


@dataclass(frozen=True)
class PadSamples:
    """Pad-frame sample points of each part (metres in L) and the width that decides if a part is resolvable."""

    green: np.ndarray  # the first ``green_outer`` lie on the annulus outside the ring (needs no yaw)
    green_outer: int
    ring: np.ndarray
    h: np.ndarray
    arrow: np.ndarray
    arrow_twin_green: np.ndarray  # green at the arrow's place turned by half a turn
    arrow_ref: np.ndarray  # green right beside the arrow: the same light falls on both (a shadow edge may cross the pad)
    arrow_halo: np.ndarray  # a circle round the arrow, clear of it and of the ring: green, unless a line crosses there
    widths: dict[str, float]

    @staticmethod
    def of(pad: PadGeometry) -> "PadSamples":
        ring_out = pad.ring_radius + pad.ring_width / 2
        # Green: the annulus between ring and rim (away from the arrow), and inside the ring beside the H.
        a = np.radians(np.arange(30.0, 331.0, 20.0))
        r_out = 0.5 * (ring_out + pad.disc_radius)
        green_out = np.column_stack((r_out * np.cos(a), r_out * np.sin(a)))
        leg_outer = pad.h_leg_offset_y + pad.h_leg_width_y / 2
        ring_in = pad.ring_radius - pad.ring_width / 2
        y_beside = 0.5 * (leg_outer + ring_in)
        green_in = np.array([(x, s * y_beside) for x in (-0.04, 0.0, 0.04) for s in (1.0, -1.0)])
        # Between the legs, above and below the bar.
        x_gap = 0.5 * (pad.h_bar_width_x / 2 + pad.h_leg_length_x / 2)
        green_gap = np.array([(s * x_gap, 0.0) for s in (1.0, -1.0)])
        b = np.radians(np.arange(0.0, 360.0, 15.0))
        ring = np.column_stack((pad.ring_radius * np.cos(b), pad.ring_radius * np.sin(b)))
        xs = np.linspace(-0.4, 0.4, 7) * pad.h_leg_length_x
        h = np.array([(x, s * pad.h_leg_offset_y) for x in xs for s in (1.0, -1.0)] + [(0.0, y) for y in np.linspace(-0.3, 0.3, 3) * pad.h_bar_length_y])
        # The arrow's base sits on the ring: sample (and judge the size of) only its part clear of the ring, else a
        # thin ring blurred into the base reads as the arrow at a place where there is none.
        tri = _beyond_ring(pad.arrow_triangle, ring_out)
        centroid = tri.mean(axis=0)
        arrow = np.vstack([centroid] + [centroid + 0.45 * (v - centroid) for v in tri])
        inscribed = _inscribed_radius(tri)
        beyond = 0.5 * (pad.arrow_distance + pad.disc_radius)
        half_base = abs(pad.arrow_base_left[1] - pad.arrow_base_right[1]) / 2
        side = np.radians(np.array([-1.0, 1.0])) * np.degrees(2.2 * half_base / centroid[0])
        arrow_ref = np.vstack([[beyond, 0.0], [beyond, 0.5 * half_base], [beyond, -0.5 * half_base]]
                              + [[centroid[0] * math.cos(a), centroid[0] * math.sin(a)] for a in side])
        # 10° apart, closer than a rope is wide, so a line through the arrow's place crosses at least one of them.
        halo_radius = float(np.max(np.hypot(*(tri - centroid).T))) + _HALO_CLEARANCE_M
        phi = np.radians(np.arange(0.0, 360.0, 10.0))
        halo = centroid + halo_radius * np.column_stack((np.cos(phi), np.sin(phi)))
        off_ring = np.abs(np.hypot(*halo.T) - pad.ring_radius) > pad.ring_width / 2 + _HALO_RING_MARGIN_M
        arrow_halo = halo[off_ring & (np.hypot(*halo.T) < pad.disc_radius - _HALO_RING_MARGIN_M)]
        return PadSamples(
            green=np.vstack((green_out, green_in, green_gap)),
            green_outer=len(green_out),
            ring=ring,
            h=h,
            arrow=arrow,
            arrow_twin_green=-arrow,
            arrow_ref=arrow_ref,
            arrow_halo=arrow_halo,
            widths={"ring": pad.ring_width, "h": min(pad.h_leg_width_y, pad.h_bar_width_x), "arrow": 2.0 * inscribed},
        )


@dataclass(frozen=True)
class PartContrast:
    """Brightness of the ring and the H over the green, in units of the green's spread; the arrow's (and its twin
    place's) over the green beside it, as a ratio to that green; None when not judged."""

    ring: float | None
    h: float | None
    arrow: float | None
    twin: float | None  # the arrow's place under the half-turned hypothesis
    arrow_in_view: bool  # enough of the arrow's place is in the image (however small it is there)
    twin_in_view: bool
    green_level: float
    green_spread: float
    ring_ratio: float | None = None  # (ring − green) / green: what an orange part looks like in this frame's light
    h_ratio: float | None = None
    # How much bluer each place is than the green beside it, per unit of its brightness step: orange and the green
    # both carry almost no blue, white or a grey rope as much blue as brightness (None: no colour given, or no step).
    arrow_blue: float | None = None
    twin_blue: float | None = None
    # Is each place part of something bright that runs on past it (a rope), rather than the arrow alone? None: not judged.
    arrow_crossed: bool | None = None
    twin_crossed: bool | None = None
    # The ring's and the H's step over the green in the red channel, in its spread: over-exposure washes the green
    # towards white and orange towards yellow, leaving little brightness step but all of the red one.
    ring_red: float | None = None
    h_red: float | None = None


def _level_and_noise(values: np.ndarray) -> tuple[float, float]:
    """A sample's median and its robust spread (1.4826 × MAD), plus 2 DN for quantisation and compression."""
    level = median(values)
    return level, 1.4826 * median(np.abs(values - level)) + 2.0


def part_contrast(
    luma: np.ndarray,
    sim: Similarity,
    roll: float,
    pitch: float,
    camera: CameraModel,
    samples: PadSamples,
    yaw_known: bool = True,
    image_bgr: np.ndarray | None = None,
) -> PartContrast | None:
    """Sample every part's predicted place in ``luma`` (the full-resolution brightness) under one hypothesis.

    None when too little green is in view to judge anything. Without a yaw (``yaw_known`` False) only the
    green outside the ring is a reference: the rest depends on which way the H is turned. ``image_bgr`` (the
    frame) adds how blue the arrow's two places are: what tells orange from a pale rope; and the ring's and the
    H's step over the green in red.
    """
    f = 0.5 * (camera.fx + camera.fy)
    px_per_m = sim.scale * f
    parts = (samples.green, samples.ring, samples.h, samples.arrow, samples.arrow_twin_green, samples.arrow_ref, -samples.arrow_ref,
             samples.arrow_halo, -samples.arrow_halo)
    counts = [len(p) for p in parts]
    pix = from_level_plane(sim.apply(np.vstack(parts)), camera, roll, pitch)
    h, w = luma.shape[:2]
    inside = np.isfinite(pix).all(axis=1)
    inside &= (pix[:, 0] >= _BORDER_PX) & (pix[:, 0] <= w - 1 - _BORDER_PX) & (pix[:, 1] >= _BORDER_PX) & (pix[:, 1] <= h - 1 - _BORDER_PX)
    safe = np.where(inside[:, None], pix, 0.0).astype(np.float32)
    map_x, map_y = safe[:, 0].reshape(1, -1), safe[:, 1].reshape(1, -1)
    values = cv2.remap(luma, map_x, map_y, cv2.INTER_LINEAR).reshape(-1).astype(np.float64)
    ends = list(itertools.accumulate(counts))

    def by_part(a: np.ndarray) -> list[np.ndarray]:
        return [a[start:end] for start, end in zip([0] + ends[:-1], ends)]

    vals, ins = by_part(values), by_part(inside)
    blues, reds = None, None
    if image_bgr is not None:
        # All three channels in one remap of the frame, with the weights a channel alone gets: a channel of the
        # frame is not contiguous, and OpenCV copied the whole of it for each of its ~200 samples.
        colour = cv2.remap(image_bgr, map_x, map_y, cv2.INTER_LINEAR).reshape(-1, 3).astype(np.float64)
        blues, reds = by_part(colour[:, 0]), by_part(colour[:, 2])
    green_ok = ins[0] if yaw_known else ins[0] & (np.arange(counts[0]) < samples.green_outer)
    green = vals[0][green_ok]
    if len(green) < 4:
        return None
    level, spread = _level_and_noise(green)

    def judged(k: int, width_m: float, min_visible: float = _MIN_VISIBLE) -> float | None:
        if width_m * px_per_m < _MIN_PART_PX or mean(ins[k]) < min_visible:
            return None
        return (median(vals[k][ins[k]]) - level) / spread

    def step_over(k: int, ref: int) -> tuple[float, float, float]:
        """The green beside part ``k`` (sampled at ``ref``): its level, ``k``'s brightness step over it, and its noise."""
        near_level, noise = _level_and_noise(vals[ref][ins[ref]])
        return near_level, median(vals[k][ins[k]]) - near_level, noise

    def relative(k: int, ref: int, width_m: float) -> float | None:
        """(part − green beside it) / that green: a ratio, so the same in a shadow as in the sun."""
        if width_m * px_per_m < _MIN_PART_PX or mean(ins[k]) < _MIN_VISIBLE or mean(ins[ref]) < _MIN_VISIBLE:
            return None
        near_level, step, noise = step_over(k, ref)
        if abs(step) < 3.0 * noise:
            step = 0.0  # within the noise: no evidence either way in size, but it is not bright
        return step / max(near_level, 8.0)

    def blueness(k: int, ref: int) -> float | None:
        """(blue step) / (brightness step) of part ``k`` over the green beside it (``ref``); None without a clear step."""
        if blues is None or not ins[k].any() or not ins[ref].any():
            return None
        step = median(vals[k][ins[k]]) - median(vals[ref][ins[ref]])
        if step <= 3.0 * spread:
            return None
        return (median(blues[k][ins[k]]) - median(blues[ref][ins[ref]])) / step

    def crossed(k: int, ref: int, halo: int) -> bool | None:
        """Is any point of the circle round place ``k`` half as bright over the green beside it as ``k`` itself?"""
        if _HALO_CLEARANCE_M * px_per_m < _HALO_MIN_CLEARANCE_PX or mean(ins[halo]) < 0.5 or not ins[k].any() or not ins[ref].any():
            return None
        near_level, step, noise = step_over(k, ref)
        if step <= 3.0 * noise:
            return None  # nothing bright there to be part of a line
        return bool(np.any(vals[halo][ins[halo]] - near_level > max(0.5 * step, 3.0 * noise)))

    green_red = _level_and_noise(reds[0][green_ok]) if reds is not None else None

    def red_step(k: int, brightness: float | None) -> float | None:
        """Part ``k``'s red step over the green, in its spread; only for a part judged in brightness."""
        if green_red is None or brightness is None:
            return None
        red_level, red_spread = green_red
        step = median(reds[k][ins[k]]) - red_level
        # Orange and white are nearly as red as the sensor goes; colour bled by compression from a part a few
        # pixels away is a fraction of that: a red step under half the headroom is no evidence.
        return step / red_spread if step >= 0.5 * (255.0 - red_level) else None

    ring_rel = None
    # Judging the ring wants much of it in view; saying how bright orange is here wants a few of its samples: 0.5 m up
    # with the pad at the view's edge, 7 of 24 were in view and the arrow, 1.7 times the green, was judged by nothing.
    if samples.widths["ring"] * px_per_m >= _MIN_PART_PX and mean(ins[1]) >= _MIN_VISIBLE_CALIBRATION:
        ring_rel = (median(vals[1][ins[1]]) - level) / max(level, 8.0)
    arrow_resolvable = samples.widths["arrow"] * px_per_m >= _MIN_PART_PX
    ring, h = judged(1, samples.widths["ring"], _MIN_VISIBLE_LONG), judged(2, samples.widths["h"], _MIN_VISIBLE_LONG)
    return PartContrast(
        ring=ring,
        h=h,
        arrow=relative(3, 5, samples.widths["arrow"]),
        twin=relative(4, 6, samples.widths["arrow"]),
        arrow_in_view=bool(mean(ins[3]) >= _MIN_VISIBLE),
        twin_in_view=bool(mean(ins[4]) >= _MIN_VISIBLE),
        green_level=level,
        green_spread=spread,
        ring_ratio=ring_rel,
        h_ratio=None if h is None else (median(vals[2][ins[2]]) - level) / max(level, 8.0),
        arrow_blue=blueness(3, 5) if arrow_resolvable and mean(ins[3]) >= _MIN_VISIBLE else None,
        twin_blue=blueness(4, 6) if arrow_resolvable and mean(ins[4]) >= _MIN_VISIBLE else None,
        arrow_crossed=crossed(3, 5, 7) if arrow_resolvable else None,
        twin_crossed=crossed(4, 6, 8) if arrow_resolvable else None,
        ring_red=red_step(1, ring),
        h_red=red_step(2, h),
    )


def model_disagrees(contrast: PartContrast | None, min_contrast: float, with_h: bool = True) -> str | None:
    """Why the ring or the H is not where the hypothesis puts them (None: they are, or cannot be judged).

    ``with_h`` False judges the ring alone: without a yaw only the ring's place is predicted. A part stands out
    from the green in brightness or in red (over-exposed, the ring is as bright as the green but far redder).
    """
    if contrast is None:
        return None
    for name, value, red in (("ring", contrast.ring, contrast.ring_red), ("H", contrast.h if with_h else None, contrast.h_red)):
        if value is not None and red is not None:
            value = max(value, red)
        if value is not None and value < min_contrast:
            return f"the {name} is not where the pose puts it (contrast {value:.1f} < {min_contrast:g})"
    return None


def half_turn_evidence(contrast: PartContrast | None, min_contrast: float) -> tuple[ArrowSeen, ArrowSeen]:
    """(this hypothesis, its half-turned twin): is the arrow where each puts it?

    The expected arrow contrast is the ring's (same orange) when the ring is judged, else half the H's
    (orange is about half as bright over the green as white); found above half of that, absent below
    a fifth of it, and neither in between. With neither ring nor H to calibrate it, nothing is judged.
    When the other place is out of view the evidence is one-sided and must be stronger
    (``_ONE_SIDED_FOUND``: motion blur smeared the ring or H into half the expected contrast at the wrong
    place). Bright but far brighter than orange (``_BRIGHTER_THAN_ORANGE``) or as blue as it is bright
    (``_BLUER_THAN_ORANGE``) is white, glare or a pale rope: ``UNCLEAR``, which also keeps the other place from
    deciding alone. A bright place with something as bright on the circle round it may be a tan rope: it is
    found only when the other place is plainly green (the arrow is at one of the two), else ``UNCLEAR`` too.
    """
    if contrast is None or (contrast.ring_ratio is None and contrast.h_ratio is None):
        return ArrowSeen.UNSEEN, ArrowSeen.UNSEEN
    expected = contrast.ring_ratio if contrast.ring_ratio is not None else 0.5 * float(contrast.h_ratio)
    if expected <= 0.0:
        return ArrowSeen.UNSEEN, ArrowSeen.UNSEEN

    def seen(value: float | None, other: float | None, blue: float | None) -> ArrowSeen:
        if value is None:
            return ArrowSeen.UNSEEN
        found = (_ONE_SIDED_FOUND if other is None else 0.5) * expected
        if value > _BRIGHTER_THAN_ORANGE * expected or (value > found and blue is not None and blue > _BLUER_THAN_ORANGE):
            return ArrowSeen.UNCLEAR
        if value > found:
            return ArrowSeen.FOUND
        if value < 0.2 * expected:
            return ArrowSeen.ABSENT
        return ArrowSeen.UNSEEN

    def alone(state: ArrowSeen, crossed: bool | None, other: ArrowSeen) -> ArrowSeen:
        return ArrowSeen.UNCLEAR if state is ArrowSeen.FOUND and crossed and other is not ArrowSeen.ABSENT else state

    mine, twin = seen(contrast.arrow, contrast.twin, contrast.arrow_blue), seen(contrast.twin, contrast.arrow, contrast.twin_blue)
    return alone(mine, contrast.arrow_crossed, twin), alone(twin, contrast.twin_crossed, mine)


def _beyond_ring(tri: np.ndarray, ring_out: float) -> np.ndarray:
    """The arrow's triangle (apex first, on the x axis) cut at the ring's outer edge: the part of it outside the ring."""
    apex, left, right = tri
    if left[0] >= ring_out:
        return tri
    cut = (ring_out - apex[0]) / (left[0] - apex[0])  # along each side from the apex
    return np.array([apex, apex + cut * (left - apex), apex + cut * (right - apex)])


def _inscribed_radius(tri: np.ndarray) -> float:
    a, b, c = (float(np.hypot(*(tri[(i + 1) % 3] - tri[i]))) for i in range(3))
    (ux, uy), (vx, vy) = tri[1] - tri[0], tri[2] - tri[0]
    area = 0.5 * abs(float(ux * vy - uy * vx))
    return 2.0 * area / (a + b + c) if a + b + c > 0 else 0.0


def half_turned(sim: Similarity) -> Similarity:
    """The H's symmetric twin of a hypothesis: the same corners, the pad turned by half a turn."""
    return Similarity(sim.scale, math.remainder(sim.yaw + math.pi, 2 * math.pi), sim.tx, sim.ty, sim.covariance, sim.rms)
