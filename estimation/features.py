"""Low-level features: the disc edge and the corners (thesis §4.1.2–4.1.3), plus sub-pixel versions.

The thesis functions (``thesis_*``) follow the text: flood fill + Canny on the
green mask, Harris on a blurred mask with connected-component centroids refined
by ``cornerSubPix``, and the 51-px-blur intensity test that keeps corners with
about 75 % white around them. The default pipeline uses the contour of the
disc refined to a fraction of a pixel along the edge normal, and the polygon of
the white H, whose concave vertices are the four inner corners.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from estimation.ellipse import Ellipse
from estimation.stats import mean


# --------------------------------------------------------------------------- thesis §4.1.2


def fill_disc(mask: np.ndarray) -> np.ndarray:
    """The green mask with everything it encloses filled (thesis: floodFill from the top-left corner).

    The background is flood-filled from the image border; whatever it cannot
    reach (ring, arrow, H inside the disc) becomes part of the solid disc.
    """
    h, w = mask.shape
    padded = np.zeros((h + 2, w + 2), np.uint8)
    padded[1:-1, 1:-1] = mask
    flood = padded.copy()
    cv2.floodFill(flood, None, (0, 0), 255)
    holes = cv2.bitwise_not(flood)[1:-1, 1:-1]
    return cv2.bitwise_or(mask, holes)


def close_disc(mask: np.ndarray, kernel_px: int = 15, iterations: int = 6) -> np.ndarray:
    """The green mask closed over everything it surrounds (the thesis' "pixels inside green").

    A morphological closing (dilate, then erode with nothing beyond the border) fills the ring, the arrow and
    the H even when the disc runs out of the picture, where a flood fill from the border leaks in through the
    ring and leaves the H outside (0.5 m above the pad).
    """
    kernel = np.ones((kernel_px, kernel_px), np.uint8)
    grown = cv2.dilate(mask, kernel, iterations=iterations)
    return cv2.erode(grown, kernel, iterations=iterations, borderType=cv2.BORDER_CONSTANT, borderValue=0)


def thesis_edge_points(green_mask: np.ndarray, low: float, high: float, aperture: int) -> np.ndarray:
    """Canny edge points (x, y) of the filled green disc (Listing 4.3)."""
    filled = fill_disc(green_mask)
    edges = cv2.Canny(filled, low, high, apertureSize=aperture)
    rows, cols = np.nonzero(edges == 255)
    return np.column_stack((cols, rows)).astype(np.float64)


def touches_border(mask: np.ndarray, margin: int = 1) -> bool:
    """Whether any set pixel lies within ``margin`` of the image border (§4.1.5 method choice)."""
    if margin <= 0:
        margin = 1
    return bool(mask[:margin].any() or mask[-margin:].any() or mask[:, :margin].any() or mask[:, -margin:].any())


# --------------------------------------------------------------------------- thesis §4.1.3


def thesis_corners(
    mask: np.ndarray,
    blur_px: int,
    block: int,
    aperture: int,
    k: float,
    threshold: float,
    window_px: int,
    max_iter: int,
    eps: float,
    border_margin_px: int,
) -> np.ndarray:
    """Harris corner areas → centroids → ``cornerSubPix`` (Listing 4.6); corners near the border dropped."""
    if not mask.any():
        return np.zeros((0, 2))
    ksize = blur_px | 1
    image = cv2.GaussianBlur(mask, (ksize, ksize), 0)
    response = cv2.cornerHarris(np.float32(image), block, aperture, k)
    peak = float(response.max())
    if peak <= 0:
        return np.zeros((0, 2))
    areas = np.uint8(response > threshold * peak) * 255
    count, _, _, centroids = cv2.connectedComponentsWithStats(areas)
    if count <= 1:
        return np.zeros((0, 2))
    centroids = np.float32(centroids[1:]).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_MAX_ITER + cv2.TERM_CRITERIA_EPS, max_iter, eps)
    corners = cv2.cornerSubPix(image, centroids, (window_px, window_px), (-1, -1), criteria).reshape(-1, 2)
    h, w = mask.shape
    m = border_margin_px
    keep = (corners[:, 0] >= m) & (corners[:, 0] < w - m) & (corners[:, 1] >= m) & (corners[:, 1] < h - m)
    return corners[keep].astype(np.float64)


def local_intensity(mask: np.ndarray, blur_px: int) -> np.ndarray:
    """Average of the mask around every pixel (the 51-px Gaussian blur of §4.1.3)."""
    ksize = blur_px | 1
    return cv2.GaussianBlur(mask, (ksize, ksize), 0)


def sample(image: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Values of a single-channel image at (x, y) points, nearest pixel, clipped to the image."""
    if len(points) == 0:
        return np.zeros(0)
    h, w = image.shape[:2]
    cols = np.clip(np.rint(points[:, 0]).astype(int), 0, w - 1)
    rows = np.clip(np.rint(points[:, 1]).astype(int), 0, h - 1)
    return image[rows, cols].astype(np.float64)


def inner_corners(corners: np.ndarray, averages: np.ndarray, low: float, high: float) -> np.ndarray:
    """Keep corners whose surrounding average lies in [low, high] (≈ 75 % white: a 270° corner)."""
    values = sample(averages, corners)
    return corners[(values >= low) & (values <= high)]


# --------------------------------------------------------------------------- default: sub-pixel disc edge


def greenness(image_bgr: np.ndarray) -> np.ndarray:
    """G − (R + B)/2 as float32: high on the green disc, near zero on grey deck, white and orange's blue-free mix."""
    return cv2.transform(image_bgr.astype(np.float32), np.array([[-0.5, 1.0, -0.5]], np.float32))


def outer_contours(mask: np.ndarray, window: tuple[slice, slice] | None = None, method: int = cv2.CHAIN_APPROX_NONE) -> tuple[np.ndarray, ...]:
    """The outer contours of a binary mask, in frame coordinates.

    ``window`` (rows, columns), when given, holds every pixel of the mask: the contours are traced there only (the
    tracing costs with the size of the image it scans). OpenCV pads what it traces with empty pixels, so a blob cut
    by the window's edge keeps the outline the whole frame gives it.
    """
    image, offset = mask, (0, 0)
    if window is not None:
        image, offset = mask[window], (window[1].start, window[0].start)
    return cv2.findContours(image, cv2.RETR_EXTERNAL, method, offset=offset)[0]


def disc_contour(green_mask: np.ndarray, min_area_px: float, window: tuple[slice, slice] | None = None) -> np.ndarray | None:
    """Outer contour (N×2, int pixels) of the largest green blob, or None when there is none big enough.
    ``window``: see :func:`outer_contours`."""
    contours = outer_contours(green_mask, window)
    if not contours:
        return None
    big = [c for c in contours if cv2.contourArea(c) >= min_area_px]
    if not big:
        return None
    # Close above the pad the ring splits the green: the piece reaching out to the rim spans the widest hull.
    best = big[0] if len(big) == 1 else max(big, key=lambda c: cv2.contourArea(cv2.convexHull(c)))
    return best.reshape(-1, 2)


def hull_mask(contour: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Filled convex hull of a contour: the pad region even when the H is cut by the image border."""
    mask = np.zeros(shape, np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(contour.reshape(-1, 1, 2).astype(np.int32, copy=False)), 255)
    return mask


def green_hull(green_mask: np.ndarray, min_area_px: float, share: float = 0.05, window: tuple[slice, slice] | None = None) -> np.ndarray | None:
    """Convex hull of all sizeable green pieces: close above the pad the H and ring cut the disc apart.
    ``window``: see :func:`outer_contours`."""
    contours = outer_contours(green_mask, window, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    areas = [cv2.contourArea(c) for c in contours]
    largest = max(areas)
    if largest < min_area_px:
        return None
    points = np.vstack([c.reshape(-1, 2) for c, a in zip(contours, areas) if a >= share * largest])
    return hull_mask(points, green_mask.shape)


def interior_mask(contour: np.ndarray, shape: tuple[int, int], margin_px: int = 2) -> np.ndarray:
    """Which contour points are a real disc edge, not the image border cutting the disc."""
    h, w = shape
    c = contour
    return (c[:, 0] >= margin_px) & (c[:, 0] < w - margin_px) & (c[:, 1] >= margin_px) & (c[:, 1] < h - margin_px)


def contour_normals(contour: np.ndarray, mask: np.ndarray, reach: int = 3) -> np.ndarray:
    """Outward unit normals along an ordered contour, from the local tangent (±``reach`` points).

    Local, so a short arc of the rim gets good normals where a global ellipse fit would not;
    the outward side is the one where ``mask`` is empty.
    """
    c = contour.astype(np.float64)
    k = reach % len(c)
    # The point ``reach`` ahead minus the one ``reach`` behind, round the closed contour (np.roll's slicing, without
    # its overhead: ~40 µs on a rim's 2000 points).
    tangent = np.concatenate((c[k:], c[:k])) - np.concatenate((c[len(c) - k:], c[: len(c) - k]))
    normal = np.column_stack((tangent[:, 1], -tangent[:, 0]))
    normal /= np.maximum(np.hypot(normal[:, 0], normal[:, 1]), 1e-12)[:, None]
    h, w = mask.shape
    probe = np.rint(c + 2.5 * normal).astype(int)
    inside = mask[np.clip(probe[:, 1], 0, h - 1), np.clip(probe[:, 0], 0, w - 1)] > 0
    # One orientation for the whole contour (majority vote), robust to single noisy points.
    if mean(inside) > 0.5:
        normal = -normal
    return normal


def interior_edge_points(contour: np.ndarray, shape: tuple[int, int], margin_px: int = 2) -> np.ndarray:
    """Contour points that are a real disc edge, not the image border cutting the disc."""
    h, w = shape
    c = contour
    keep = (c[:, 0] >= margin_px) & (c[:, 0] < w - margin_px) & (c[:, 1] >= margin_px) & (c[:, 1] < h - margin_px)
    return c[keep].astype(np.float64)


@dataclass(frozen=True)
class EdgeProfile:
    """Sub-pixel edge points, their contrast (inside minus outside level), which inputs they came from, and the
    width of each step's ramp (px between its 75 % and 25 % levels: a sharp edge's is about a pixel, a blurred
    one's grows with the blur across it)."""

    points: np.ndarray
    contrast: np.ndarray
    kept: np.ndarray | None = None
    ramp_px: np.ndarray | None = None  # only when asked for


def refine_edge_points(
    scalar: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    half_length_px: float,
    step_px: float = 0.5,
    min_contrast: float = 10.0,
    kept: bool = False,
    passes: int = 1,
    ramp: bool = False,
) -> EdgeProfile:
    """Move each edge point along its outward normal to where the scalar crosses half-way.

    The crossing of the mid level between the inside and outside plateaus is
    an unbiased edge locator for a blurred step (unlike the gradient peak of
    an asymmetric profile), and is found by linear interpolation between
    samples. Points without a clear step (contrast below ``min_contrast``) or
    with several crossings are dropped. With ``passes`` > 1 each later pass
    reads the crossing again from a window centred on the previous one: a
    window off the edge cuts a blurred step's ramp short on one side, which
    moves the half-way level and so the crossing. With ``ramp`` the last pass
    also reads each step's ramp width (``EdgeProfile.ramp_px``).
    """
    if len(points) == 0:
        return EdgeProfile(np.zeros((0, 2)), np.zeros(0), np.zeros(0, int) if kept else None, np.zeros(0) if ramp else None)
    if passes > 1:
        first = refine_edge_points(scalar, points, normals, half_length_px, step_px, min_contrast, True, passes - 1)
        again = refine_edge_points(scalar, first.points, normals[first.kept], half_length_px, step_px, min_contrast, True, 1, ramp)
        return EdgeProfile(again.points, again.contrast, first.kept[again.kept] if kept else None, again.ramp_px)
    offsets = np.arange(-half_length_px, half_length_px + 1e-9, step_px)
    # Sample positions computed in float64 and rounded once to the float32 maps, without a float64 temporary.
    xs = np.empty((len(points), len(offsets)), np.float32)
    ys = np.empty_like(xs)
    np.add(points[:, 0:1], normals[:, 0:1] * offsets, out=xs, casting="same_kind")
    np.add(points[:, 1:2], normals[:, 1:2] * offsets, out=ys, casting="same_kind")
    prof = cv2.remap(scalar, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    offset, good, outside, contrast = _step_crossings(prof, offsets, step_px, min_contrast)
    refined = points + normals * offset[:, None]
    width = _ramp_widths(prof, good, outside, contrast, offsets, step_px) if ramp else None
    return EdgeProfile(refined[good], contrast[good], np.flatnonzero(good) if kept else None, width)


def refine_pooled_edge_points(
    scalar: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    pool: int,
    half_length_px: float,
    step_px: float = 0.5,
    min_contrast: float = 10.0,
    passes: int = 2,
) -> EdgeProfile:
    """:func:`refine_edge_points` on the mean profile of each run of ``pool`` consecutive points (what is left over
    at the end is dropped): where one point's step is lost in noise, ``pool`` of them read the same crossing
    offset with √pool less noise. Each point is sampled along its own normal, so the mean is of offsets from
    the points (a curve's bend does not enter). One point comes back per run, the mean of its points each moved
    along its normal by the pooled crossing, so the points stay independent and their count honest.
    ``EdgeProfile.kept`` indexes the runs; ``ramp_px`` is the pooled steps' width.
    """
    runs = len(points) // pool
    if runs == 0:
        return EdgeProfile(np.zeros((0, 2)), np.zeros(0), np.zeros(0, int), np.zeros(0))
    pts = points[: runs * pool].reshape(runs, pool, 2)
    nrm = normals[: runs * pool].reshape(runs, pool, 2)
    offsets = np.arange(-half_length_px, half_length_px + 1e-9, step_px)
    shift = np.zeros(runs)
    good = np.ones(runs, bool)
    for _ in range(passes):
        # A later pass reads from a window centred on the crossing found before (see refine_edge_points).
        centre = pts + nrm * shift[:, None, None]
        xs = (centre[..., 0:1] + nrm[..., 0:1] * offsets).reshape(runs * pool, -1).astype(np.float32)
        ys = (centre[..., 1:2] + nrm[..., 1:2] * offsets).reshape(runs * pool, -1).astype(np.float32)
        prof = cv2.remap(scalar, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
        prof = prof.reshape(runs, pool, -1).mean(axis=1)
        offset, clear, outside, contrast = _step_crossings(prof, offsets, step_px, min_contrast)
        good &= clear
        shift = shift + np.where(good, offset, 0.0)
    width = _ramp_widths(prof, good, outside, contrast, offsets, step_px)
    refined = (pts + nrm * shift[:, None, None]).mean(axis=1)
    return EdgeProfile(refined[good], contrast[good], np.flatnonzero(good), width)


def _step_crossings(prof: np.ndarray, offsets: np.ndarray, step_px: float, min_contrast: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per profile (inside first): where it crosses half-way between its end plateaus, whether that is one clear step
    (a single crossing, contrast above ``min_contrast``), its outside level and its contrast."""
    inside = 0.5 * (prof[:, 0] + prof[:, 1])  # the mean of two samples, without np.mean's overhead
    outside = 0.5 * (prof[:, -2] + prof[:, -1])
    contrast = inside - outside
    offset, n_changes = _first_drop_below(prof, 0.5 * (inside + outside), offsets, step_px)
    return offset, (n_changes == 1) & (contrast > min_contrast) & np.isfinite(offset), outside, contrast


def _ramp_widths(prof: np.ndarray, good: np.ndarray, outside: np.ndarray, contrast: np.ndarray, offsets: np.ndarray, step_px: float) -> np.ndarray:
    """The good profiles' ramp widths: px from their 75 % to their 25 % level."""
    low, high = (outside + 0.25 * contrast)[good], (outside + 0.75 * contrast)[good]
    return _first_drop_below(prof[good], low, offsets, step_px)[0] - _first_drop_below(prof[good], high, offsets, step_px)[0]


def _first_drop_below(prof: np.ndarray, level: np.ndarray, offsets: np.ndarray, step_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Per profile, the offset (linearly interpolated) where it first drops from above ``level`` to below it, and how
    many times it does."""
    above = prof > level[:, None]
    change = above[:, :-1] > above[:, 1:]
    n_changes = change.view(np.uint8) @ np.ones(change.shape[1], np.uint8)  # a row's count: a third of a bool sum's cost
    idx = np.argmax(change, axis=1)
    rows = np.arange(len(prof))
    p0 = prof[rows, idx]
    p1 = prof[rows, idx + 1]  # idx indexes the len - 1 steps: idx + 1 is a sample
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = (p0 - level) / (p0 - p1)
    return offsets[idx] + np.minimum(np.maximum(frac, 0.0), 1.0) * step_px, n_changes


def ellipse_normals(ellipse: Ellipse, points: np.ndarray) -> np.ndarray:
    """Outward unit normals of the ellipse's conic at (near) the given points."""
    a, b, c, d, e, _ = ellipse.conic
    x, y = points[:, 0], points[:, 1]
    g = np.column_stack((2 * a * x + b * y + d, b * x + 2 * c * y + e))
    return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)


# --------------------------------------------------------------------------- default: the H polygon


@dataclass(frozen=True)
class HPolygon:
    """Vertices of the white H's outline (sub-pixel), split by convexity; border-cut vertices removed."""

    inner: np.ndarray  # concave vertices: the four inner corners where bar meets legs
    outer: np.ndarray  # convex vertices: the leg ends
    centroid: tuple[float, float]
    area_px: float
    complete: bool  # the outline does not touch the image border


def h_polygon(
    white_mask: np.ndarray,
    gray: np.ndarray,
    min_area_px: float,
    epsilon_frac: float,
    window_px: int,
    within: np.ndarray | None = None,
    window: tuple[slice, slice] | None = None,
) -> HPolygon | None:
    """Find the H as the largest white blob (inside ``within`` if given) and classify its polygon's vertices.
    ``window``: see :func:`outer_contours`."""
    mask = white_mask if within is None else cv2.bitwise_and(white_mask, within)
    contours = outer_contours(mask, window)
    if not contours:
        return None
    best = max(contours, key=cv2.contourArea)
    area = float(cv2.contourArea(best))
    if area < min_area_px:
        return None
    perimeter = cv2.arcLength(best, True)
    poly = cv2.approxPolyDP(best, min(max(epsilon_frac * perimeter, 1.0), 3.0), True).reshape(-1, 2).astype(np.float64)
    h, w = mask.shape
    moments = cv2.moments(best)
    centroid = (moments["m10"] / moments["m00"], moments["m01"] / moments["m00"]) if moments["m00"] else tuple(poly.mean(axis=0))
    pts = best.reshape(-1, 2)
    complete = not bool(((pts[:, 0] <= 1) | (pts[:, 0] >= w - 2) | (pts[:, 1] <= 1) | (pts[:, 1] >= h - 2)).any())
    if len(poly) < 3:
        return None
    prev = np.roll(poly, 1, axis=0)
    nxt = np.roll(poly, -1, axis=0)
    cross = (poly[:, 0] - prev[:, 0]) * (nxt[:, 1] - poly[:, 1]) - (poly[:, 1] - prev[:, 1]) * (nxt[:, 0] - poly[:, 0])
    orientation = np.sign(cv2.contourArea(best.astype(np.float32), oriented=True)) or 1.0
    # OpenCV's oriented area is negative for clockwise-in-image contours; convex vertices turn with it.
    convex = np.sign(cross) == orientation
    margin = 3
    on_border = (poly[:, 0] < margin) | (poly[:, 0] > w - 1 - margin) | (poly[:, 1] < margin) | (poly[:, 1] > h - 1 - margin)
    keep = ~on_border
    # Vertices created where the border cuts the H have a border neighbour; they are not H corners either.
    keep &= ~(np.roll(on_border, 1) & np.roll(on_border, -1))
    if keep.any() and window_px > 0:
        refined = poly.copy()
        criteria = (cv2.TERM_CRITERIA_MAX_ITER + cv2.TERM_CRITERIA_EPS, 30, 0.01)
        sel = refined[keep].astype(np.float32).reshape(-1, 1, 2)
        refined[keep] = cv2.cornerSubPix(gray, sel, (window_px, window_px), (-1, -1), criteria).reshape(-1, 2)
        poly = refined
    return HPolygon(poly[keep & ~convex], poly[keep & convex], (float(centroid[0]), float(centroid[1])), area, complete)


def is_corner(gray: np.ndarray, points: np.ndarray, half_px: int, min_ratio: float = 0.15, min_gradient: float = 25.0) -> np.ndarray:
    """Whether each point has a corner around it: both eigenvalues of the local structure tensor large.

    ``cornerSubPix`` returns its start point unchanged on a flat patch or slides along an edge, so a
    refined point is only evidence when gradients in two directions surround it.
    """
    if len(points) == 0:
        return np.zeros(0, bool)
    size = (2 * half_px + 3, 2 * half_px + 3)
    patches = np.stack([cv2.getRectSubPix(gray, size, (float(x), float(y))) for x, y in points]).astype(np.float32)
    gx = 0.5 * (patches[:, 1:-1, 2:] - patches[:, 1:-1, :-2])
    gy = 0.5 * (patches[:, 2:, 1:-1] - patches[:, :-2, 1:-1])
    a = (gx * gx).mean(axis=(1, 2))
    b = (gx * gy).mean(axis=(1, 2))
    c = (gy * gy).mean(axis=(1, 2))
    root = np.sqrt((a - c) ** 2 / 4 + b * b)
    high, low = (a + c) / 2 + root, (a + c) / 2 - root
    return (high > min_gradient) & (low > min_ratio * high)
