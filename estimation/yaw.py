"""Full-circle yaw from the whole pad pattern, at any height where the disc is resolvable.

Once the disc's centre and scale are known on the level image plane (see
``estimation.pose``), rotation about the pad centre is the only unknown, so
we sample the image on a polar grid about the pad centre and find the angular
shift that best matches a polar picture of the pad (white H and orange arrow)
drawn from its geometry: one circular cross-correlation (FFT) plus a parabolic
peak. The H fixes the angle modulo 180°, the arrow picks the half-turn; every
pixel of both votes, which is why this keeps working at 10 m where the arrow
is two pixels long.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from estimation.camera import CameraModel
from estimation.geometry import PadGeometry
from estimation.pose import from_level_plane, level_rotation

TEMPLATE_TEXEL_M = 0.002


def pad_coverage(pad: PadGeometry, x: np.ndarray, y: np.ndarray, texel: float) -> tuple[np.ndarray, np.ndarray]:
    """Fractions (orange, white) of a texel at pad points (x, y), exact for straight edges."""

    def cover(distance: np.ndarray) -> np.ndarray:
        return np.clip(0.5 - distance / texel, 0.0, 1.0)

    radius = np.hypot(x, y)
    ring = np.abs(radius - pad.ring_radius) - pad.ring_width / 2
    tri = pad.arrow_triangle
    centroid = tri.mean(axis=0)
    arrow = None
    for i in range(3):
        p, q = tri[i], tri[(i + 1) % 3]
        edge = q - p
        normal = np.array([edge[1], -edge[0]]) / np.hypot(*edge)
        if normal @ (centroid - p) > 0:
            normal = -normal
        d = (x - p[0]) * normal[0] + (y - p[1]) * normal[1]
        arrow = d if arrow is None else np.maximum(arrow, d)
    orange = cover(np.minimum(ring, arrow))

    def box(cx: float, cy: float, hx: float, hy: float) -> np.ndarray:
        return np.maximum(np.abs(x - cx) - hx, np.abs(y - cy) - hy)

    legs = np.minimum(
        box(0.0, pad.h_leg_offset_y, pad.h_leg_length_x / 2, pad.h_leg_width_y / 2),
        box(0.0, -pad.h_leg_offset_y, pad.h_leg_length_x / 2, pad.h_leg_width_y / 2),
    )
    white = cover(np.minimum(legs, box(0.0, 0.0, pad.h_bar_width_x / 2, pad.h_bar_length_y / 2)))
    return orange, white


@dataclass(frozen=True)
class PolarGrid:
    """Radii (m) and angles (rad) of the samples, split into the H zone and the arrow zone."""

    radii: np.ndarray
    angles: np.ndarray
    arrow_rows: np.ndarray  # boolean per radius: in the arrow annulus
    xy: tuple[np.ndarray, np.ndarray]  # pad-plane x and y of every sample (radii × angles)
    points: np.ndarray  # the same samples as an (N, 1, 2) float32 list, for one perspective transform


@lru_cache(maxsize=32)
def polar_grid(pad: PadGeometry, bins: int, radial_step: float) -> PolarGrid:
    h_extent = math.hypot(pad.h_leg_length_x / 2, pad.h_leg_offset_y + pad.h_leg_width_y / 2)
    inner = np.arange(0.02, h_extent + radial_step, radial_step)
    outer_ring = pad.ring_radius + pad.ring_width / 2
    arrow = np.arange(outer_ring + 0.25 * radial_step, pad.arrow_distance + 0.5 * radial_step, max(radial_step / 2, 0.003))
    radii = np.concatenate((inner, arrow))
    angles = np.arange(bins) * (2 * math.pi / bins)
    xy = (radii[:, None] * np.cos(angles)[None, :], radii[:, None] * np.sin(angles)[None, :])
    points = np.stack((xy[0].ravel(), xy[1].ravel()), axis=1).astype(np.float32).reshape(-1, 1, 2)
    return PolarGrid(radii, angles, np.concatenate((np.zeros(len(inner), bool), np.ones(len(arrow), bool))), xy, points)


@dataclass(frozen=True)
class _ZoneTemplate:
    """One zone's zero-mean template rows with the spectra every frame's correlation needs (cached)."""

    rows: np.ndarray  # zero-mean template, float64 (radii of the zone × bins)
    spectrum: np.ndarray  # rfft of ``rows`` along the angle
    energy_spectrum: np.ndarray  # rfft of ``rows²``, for partly visible zones
    energy: float  # sum of ``rows²``, for fully visible zones


@lru_cache(maxsize=64)
def _zone_templates(pad: PadGeometry, bins: int, radial_step: float, blur_m: float) -> tuple[_ZoneTemplate, _ZoneTemplate]:
    """(arrow zone, H zone) templates, prepared once per grid and blur so a frame only transforms its samples."""
    grid = polar_grid(pad, bins, radial_step)
    out = []
    for tmpl, rows in zip(_template(pad, bins, radial_step, blur_m), (grid.arrow_rows, ~grid.arrow_rows)):
        t = _zero_mean_rows(tmpl[rows].astype(np.float64))
        out.append(_ZoneTemplate(t, np.fft.rfft(t, axis=1), np.fft.rfft(t * t, axis=1), float((t**2).sum())))
    return out[0], out[1]


def _grid_pixels(grid: PolarGrid, scale: float, tx: float, ty: float, roll: float, pitch: float, camera: CameraModel) -> tuple[np.ndarray, np.ndarray] | None:
    """Pixel maps (x, y; float32, radii × angles) of the polar samples, or None if any ray misses the ground.

    Without lens distortion, pad plane → pixels is one homography (similarity, level rotation, K), so
    a single perspective transform replaces the general per-point projection.
    """
    shape = grid.xy[0].shape
    r = level_rotation(roll, pitch, camera)
    # rays = (s·p + t, -1) · R_YC  =  (p, 1) · m
    m = np.empty((3, 3))
    m[0] = scale * r[0]
    m[1] = scale * r[1]
    m[2] = tx * r[0] + ty * r[1] - r[2]
    reach = float(grid.radii[-1])
    lowest_depth = m[2, 2] - reach * math.hypot(m[0, 2], m[1, 2])  # smallest ray depth over the sampled disc
    if (camera.distortion and np.any(camera.dist_coeffs)) or lowest_depth <= 1e-9:
        px, py = grid.xy
        w = np.empty((px.size, 2))
        w[:, 0] = scale * px.ravel() + tx
        w[:, 1] = scale * py.ravel() + ty
        pix = from_level_plane(w, camera, roll, pitch)
        if not np.all(np.isfinite(pix)):
            return None
        return pix[:, 0].reshape(shape).astype(np.float32), pix[:, 1].reshape(shape).astype(np.float32)
    homography = camera.matrix @ m.T
    pix = cv2.perspectiveTransform(grid.points, homography).reshape(shape[0], shape[1], 2)
    return np.ascontiguousarray(pix[:, :, 0]), np.ascontiguousarray(pix[:, :, 1])


@lru_cache(maxsize=64)
def _template(pad: PadGeometry, bins: int, radial_step: float, blur_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Polar (orange, white) templates of the pad at yaw zero, blurred to the camera's footprint."""
    half = pad.disc_radius + 0.02
    n = int(round(2 * half / TEMPLATE_TEXEL_M))
    centres = half - (np.arange(n) + 0.5) * TEMPLATE_TEXEL_M
    xs, ys = np.meshgrid(centres, centres, indexing="ij")  # row index ↔ x, column ↔ y
    orange, white = pad_coverage(pad, xs, ys, TEMPLATE_TEXEL_M)
    sigma = blur_m / TEMPLATE_TEXEL_M
    if sigma > 0.3:
        orange = cv2.GaussianBlur(orange.astype(np.float32), (0, 0), sigma)
        white = cv2.GaussianBlur(white.astype(np.float32), (0, 0), sigma)
    grid = polar_grid(pad, bins, radial_step)
    px = grid.radii[:, None] * np.cos(grid.angles)[None, :]
    py = grid.radii[:, None] * np.sin(grid.angles)[None, :]
    rows = ((half - px) / TEMPLATE_TEXEL_M - 0.5).astype(np.float32)
    cols = ((half - py) / TEMPLATE_TEXEL_M - 0.5).astype(np.float32)
    t_orange = cv2.remap(orange.astype(np.float32), cols, rows, cv2.INTER_LINEAR)
    t_white = cv2.remap(white.astype(np.float32), cols, rows, cv2.INTER_LINEAR)
    return t_orange, t_white


def _zero_mean_rows(a: np.ndarray) -> np.ndarray:
    return a - a.mean(axis=1, keepdims=True)


@dataclass(frozen=True)
class YawMeasurement:
    yaw: float
    sigma: float  # rad, from the peak's sharpness and the correlation noise
    peak: float  # normalised correlation at the peak (1 = perfect match)
    margin: float  # peak minus the best value half a turn away (>0: arrow resolved the 180° ambiguity)
    alternative: float  # the best yaw half a turn away (the H's symmetric twin)
    arrow_zone_used: bool = True  # False: too little of the arrow's annulus was in view, only the H voted


def correlate_yaw(
    orange_image: np.ndarray,
    white_image: np.ndarray,
    scale: float,
    tx: float,
    ty: float,
    roll: float,
    pitch: float,
    camera: CameraModel,
    pad: PadGeometry,
    bins: int,
    mismatch_exponent: float,
    sigma_scale: float,
    min_in_view: float = 0.3,
) -> YawMeasurement | None:
    """Yaw of the pad about its known centre by polar correlation of the orange and white evidence images.

    The peak's sharpness and the correlation's noise give the yaw's σ for a pattern like the model. A weaker match
    means part of the view is unlike it (occluded, shadowed, blurred) and pulls the peak in ways that noise does not
    show, so σ is divided by ``peak ** mismatch_exponent``; ``sigma_scale`` calibrates the sharpness-and-noise
    estimate against measured errors.
    """
    f = 0.5 * (camera.fx + camera.fy)
    footprint = 1.0 / (scale * f)  # metres of pad per pixel
    radial_step = min(max(footprint / 2, 0.008), 0.032)  # np.clip costs ~6 µs on a scalar
    radial_step = float(2.0 ** round(math.log2(radial_step / 0.008))) * 0.008  # few cached grids
    # Blur the template like one pixel blurs the pad (quantised in half-octaves so templates are cached).
    blur = 0.5 * float(2.0 ** (round(2 * math.log2(max(footprint, 1e-4))) / 2))
    grid = polar_grid(pad, bins, radial_step)
    maps = _grid_pixels(grid, scale, tx, ty, roll, pitch, camera)
    if maps is None:
        return None
    mx, my = maps
    h, wd = orange_image.shape[:2]
    inside = (mx >= 0) & (mx <= wd - 1) & (my >= 0) & (my <= h - 1)
    obs_o = cv2.remap(orange_image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    if white_image is orange_image:
        obs_w = obs_o  # one evidence image for both zones: sample it once
    else:
        obs_w = cv2.remap(white_image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    zones = _zone_templates(pad, bins, radial_step, blur)
    all_visible = bool(inside.all())
    visible = None if all_visible else inside.astype(np.float64)  # weights for the partly seen case only
    score = np.zeros(bins)
    total = 0.0
    arrow_used = False
    for obs, zone, rows in ((obs_o, zones[0], grid.arrow_rows), (obs_w, zones[1], ~grid.arrow_rows)):
        if all_visible:
            o = obs[rows]  # a copy: zero-meaned in place
            o -= o.mean(axis=1, keepdims=True)
            norm = math.sqrt(float((o**2).sum()) * zone.energy)
        else:
            vis = visible[rows]
            if vis.mean() < min_in_view:
                continue  # too little of this zone (H or arrow annulus) in view to trust a match
            count = np.maximum(vis.sum(axis=1, keepdims=True), 1.0)
            # Zero-mean over the visible samples of each radius; unseen samples contribute nothing.
            o = (obs[rows] - (obs[rows] * vis).sum(axis=1, keepdims=True) / count) * vis
            if vis.all():
                norm = math.sqrt(float((o**2).sum()) * zone.energy)
            else:
                # Normalise against the template energy that falls on visible samples at each shift.
                energy = np.fft.irfft(np.conj(np.fft.rfft(vis, axis=1)) * zone.energy_spectrum, n=bins, axis=1).sum(axis=0)
                norm = np.sqrt(np.maximum(energy, 1e-12) * float((o**2).sum()))
        if np.all(np.asarray(norm) <= 1e-9):
            continue
        spec = np.fft.rfft(o, axis=1)
        spec = np.multiply(np.conjugate(spec, out=spec), zone.spectrum, out=spec)  # in place: no spectrum-sized temporaries
        score += np.fft.irfft(spec.sum(axis=0), n=bins) / norm
        total += 1.0
        arrow_used = arrow_used or zone is zones[0]
    if total == 0:
        return None
    score /= total
    k = int(np.argmax(score))
    left, mid, right = score[(k - 1) % bins], score[k], score[(k + 1) % bins]
    curvature = left - 2 * mid + right
    delta = 0.5 * (left - right) / curvature if curvature < 0 else 0.0
    step = 2 * math.pi / bins
    yaw = (k + float(min(max(delta, -0.5), 0.5))) * step
    opposite = (k + bins // 2) % bins
    window = [(opposite + d) % bins for d in range(-bins // 36, bins // 36 + 1)]
    margin = float(mid - score[window].max())
    alternative = float(window[int(np.argmax(score[window]))]) * step
    # Peak sharpness → uncertainty: residual correlation noise over the curvature.
    steps = np.empty(bins)
    steps[0] = score[0] - score[-1]
    np.subtract(score[1:], score[:-1], out=steps[1:])
    noise = math.sqrt(max(0.0, float(steps @ steps) / bins - (float(steps.sum()) / bins) ** 2)) / math.sqrt(2)
    sigma = sigma_scale * step * max(0.05, noise / max(-curvature, 1e-9)) / max(mid, 0.05) ** mismatch_exponent if curvature < 0 else math.pi
    return YawMeasurement(math.remainder(yaw, 2 * math.pi), float(sigma), float(mid), margin, math.remainder(alternative, 2 * math.pi), arrow_used)
