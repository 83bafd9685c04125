"""The bottom camera of the simulator: ship deck, helipad and sea through the exact pinhole model.

Everything seen by the bottom camera lies on planes (the sea, the deck, the
pad), so each is drawn as a pre-built texture warped by the exact
texture→image homography of SPEC §3 (``K · [r1 r2 t] · A``). That is both
fast (one ``cv2.warpPerspective`` per plane, well under a millisecond) and
geometrically exact: a texel centre lands precisely where
``cv2.projectPoints`` puts its plane point. Each texture has a mip-map
pyramid and the level whose texel is just finer than a pixel's footprint is
used, so a view from 10 m is not aliased and one from 0.3 m is not blurry.

The pad texture is drawn analytically with exact area coverage at its
edges (signed distances, no drawing-library rounding), so edges stay
sub-pixel accurate after warping, which the vision needs for mm accuracy.

When the camera has distortion, planes are drawn with ``cv2.remap`` through
a cached per-camera table of undistorted rays; :func:`render_textured_plane`
is the general helper (e.g. for calibration chessboards).

Nothing here does I/O; the only randomness comes from the ``rng`` argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal, Sequence

import cv2
import numpy as np

from estimation.camera import CameraModel
from estimation.geometry import PadGeometry

BorderMode = Literal["transparent", "wrap", "constant"]
_BORDERS = {"transparent": cv2.BORDER_TRANSPARENT, "wrap": cv2.BORDER_WRAP, "constant": cv2.BORDER_CONSTANT}
_NOISE_BANKS_KEPT = 4  # a study draws σ per frame: one 6 MB bank per σ kept grew one process to 7 GB


# --------------------------------------------------------------------------- poses and planes


@dataclass(frozen=True)
class PlanePose:
    """A plane's frame P expressed in the pad frame L: points are ``origin + rotation @ (a, b, 0)``."""

    rotation: np.ndarray  # R_LP, 3×3
    origin: np.ndarray  # p_LP, 3

    @staticmethod
    def horizontal(height: float) -> "PlanePose":
        return PlanePose(np.eye(3), np.array([0.0, 0.0, height]))


def camera_pose(camera: CameraModel, body_position_l: np.ndarray, r_lb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_LC, camera centre in L) from the body pose: R_LC = R_LB·R_BC, c = p_B + R_LB·offset."""
    r_lb = np.asarray(r_lb, dtype=float)
    r_lc = r_lb @ camera.r_bc
    centre = np.asarray(body_position_l, dtype=float) + r_lb @ camera.offset_vector
    return r_lc, centre


def plane_to_normalized_homography(
    r_lc: np.ndarray, centre_l: np.ndarray, plane: PlanePose, texel_to_plane: np.ndarray
) -> np.ndarray:
    """Homography texel (u, v, 1) → normalised image coordinates (x/z, y/z, 1) of the camera."""
    r_cl = r_lc.T
    r_cp = r_cl @ plane.rotation
    t_cp = r_cl @ (plane.origin - centre_l)
    m = np.column_stack((r_cp[:, 0], r_cp[:, 1], t_cp))
    return m @ texel_to_plane


@lru_cache(maxsize=8)
def _undistorted_rays(camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """For each pixel of a distorted camera, its undistorted normalised ray (x, y); cached per camera."""
    ys, xs = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    pixels = np.stack((xs.ravel(), ys.ravel()), axis=1).reshape(-1, 1, 2)
    # Iterate to convergence: the default five iterations leave visible errors in the corners.
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-9)
    rays = cv2.undistortPoints(pixels, camera.matrix, camera.dist_coeffs, None, None, None, criteria)
    rays = rays.reshape(camera.height, camera.width, 2)
    return rays[..., 0].copy(), rays[..., 1].copy()


def render_textured_plane(
    image: np.ndarray,
    texture: np.ndarray,
    texel_to_plane: np.ndarray,
    plane: PlanePose,
    camera: CameraModel,
    r_lc: np.ndarray,
    centre_l: np.ndarray,
    *,
    border: BorderMode = "transparent",
) -> None:
    """Draw a textured plane into ``image`` (in place) as the camera sees it.

    ``texel_to_plane`` maps texel coordinates (u = column, v = row, texel
    centres at integers) to plane coordinates (a, b) in metres, as a 3×3
    homogeneous matrix. Pixels the texture does not cover are left as they
    are (``border="transparent"``), so planes composite back to front.
    Exact for any camera: a homography without distortion, a per-pixel ray
    table with it. The plane must lie in front of the camera where visible.
    """
    h_norm = plane_to_normalized_homography(r_lc, centre_l, plane, texel_to_plane)
    border_mode = _BORDERS[border]
    if not camera.distortion or not np.any(camera.dist_coeffs):
        h_img = camera.matrix @ h_norm
        cv2.warpPerspective(
            texture,
            np.linalg.inv(h_img),
            (camera.width, camera.height),
            dst=image,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=border_mode,
        )
        return
    ray_x, ray_y = _undistorted_rays(camera)
    inv = np.linalg.inv(h_norm)
    w = inv[2, 0] * ray_x + inv[2, 1] * ray_y + inv[2, 2]
    map_u = ((inv[0, 0] * ray_x + inv[0, 1] * ray_y + inv[0, 2]) / w).astype(np.float32)
    map_v = ((inv[1, 0] * ray_x + inv[1, 1] * ray_y + inv[1, 2]) / w).astype(np.float32)
    cv2.remap(texture, map_u, map_v, cv2.INTER_LINEAR, dst=image, borderMode=border_mode)


# --------------------------------------------------------------------------- mip-mapped textures


@dataclass(frozen=True)
class MipTexture:
    """A texture pyramid over a rectangle of its plane.

    Level 0 has ``texel_size`` metres per texel and its texel (0, 0) centred
    at plane point ``first_texel``; columns run along ``column_axis`` and rows
    along ``row_axis`` (unit vectors in plane coordinates). Each coarser level
    halves the resolution with an area average, which moves its first texel
    centre by half a fine texel along both axes: the maths in
    :meth:`texel_to_plane` keeps every level exactly aligned.
    """

    levels: tuple[np.ndarray, ...]
    texel_size: float
    first_texel: tuple[float, float]
    column_axis: tuple[float, float]
    row_axis: tuple[float, float]

    @staticmethod
    def build(
        base: np.ndarray,
        texel_size: float,
        first_texel: tuple[float, float],
        column_axis: tuple[float, float] = (1.0, 0.0),
        row_axis: tuple[float, float] = (0.0, 1.0),
        min_side: int = 8,
    ) -> "MipTexture":
        levels = [np.ascontiguousarray(base)]
        while min(levels[-1].shape[:2]) >= 2 * min_side:
            top = levels[-1]
            h, w = (top.shape[0] // 2) * 2, (top.shape[1] // 2) * 2
            levels.append(cv2.resize(top[:h, :w], (w // 2, h // 2), interpolation=cv2.INTER_AREA))
        return MipTexture(tuple(levels), texel_size, first_texel, column_axis, row_axis)

    def texel_to_plane(self, level: int) -> np.ndarray:
        s = self.texel_size * (1 << level)
        shift = 0.5 * (s - self.texel_size)  # first texel centre drifts half a fine texel per halving
        cu, ru = np.asarray(self.column_axis), np.asarray(self.row_axis)
        origin = np.asarray(self.first_texel) + shift * (cu + ru)
        return np.array([[cu[0] * s, ru[0] * s, origin[0]], [cu[1] * s, ru[1] * s, origin[1]], [0.0, 0.0, 1.0]])

    def level_for(self, metres_per_pixel: float) -> int:
        """Coarsest level whose texel is no larger than one pixel's footprint."""
        if metres_per_pixel <= self.texel_size:
            return 0
        level = int(math.floor(math.log2(metres_per_pixel / self.texel_size)))
        return max(0, min(level, len(self.levels) - 1))


def _footprint(camera: CameraModel, r_lc: np.ndarray, centre_l: np.ndarray, plane: PlanePose, point_p: np.ndarray) -> float:
    """Metres of plane per pixel near a point of interest: the finest of that point and the optical-axis hit."""
    normal = plane.rotation[:, 2]
    height = float(normal @ (centre_l - plane.origin))
    f = 0.5 * (camera.fx + camera.fy)
    candidates = []
    axis = r_lc[:, 2]
    denominator = float(-normal @ axis)
    if denominator > 1e-6 and height > 0:
        candidates.append(height / denominator / f)
    point_l = plane.origin + plane.rotation @ np.array([point_p[0], point_p[1], 0.0])
    depth = float(r_lc[:, 2] @ (point_l - centre_l))
    if depth > 1e-6:
        candidates.append(depth / f)
    return min(candidates) if candidates else 1.0


# --------------------------------------------------------------------------- scene description


@dataclass(frozen=True)
class DeckSpec:
    """The ship's flight deck around the pad (metres, pad frame L at the pad centre)."""

    length: float = 14.0  # along x (bow)
    width: float = 9.0  # along y
    pad_offset: tuple[float, float] = (0.0, 0.0)  # pad centre relative to the deck centre
    freeboard: float = 3.0  # deck height above the calm sea surface
    texel_size: float = 0.008
    colour_bgr: tuple[int, int, int] = (92, 96, 98)
    line_colour_bgr: tuple[int, int, int] = (40, 200, 230)
    grain: float = 6.0  # std of the non-slip surface's texture, DN
    seed: int = 7


@dataclass(frozen=True)
class SeaSpec:
    """A tiled, moving sea surface."""

    tile_size: float = 20.0  # metres per period of the texture
    texel_size: float = 0.04
    colour_bgr: tuple[int, int, int] = (96, 66, 24)
    foam_bgr: tuple[int, int, int] = (205, 200, 190)
    wave_contrast: float = 28.0  # DN amplitude of wave shading
    drift_velocity: tuple[float, float] = (0.6, 0.25)  # m/s of the pattern on the sea plane
    seed: int = 11


@dataclass(frozen=True)
class Lighting:
    """Sun, exposure and glare. Defaults: high sun, neutral exposure, no glare (pad colours as in SPEC)."""

    sun_elevation_rad: float = math.radians(90.0)
    sun_azimuth_rad: float = 0.0  # in the pad frame, from +x towards +y
    exposure: float = 1.0  # gain after the sun's irradiance factor
    ambient: float = 0.55  # fraction of light that is diffuse sky (not lowered by a low sun)
    glare: float = 0.0  # peak DN added by the sun's specular reflection on the sea
    glare_radius_px: float = 60.0
    tint_bgr: tuple[float, float, float] = (1.0, 1.0, 1.0)  # the light's colour as per-channel gains: dusk is warm (less blue)
    gamma: float = 1.0  # the camera's tone curve: < 1 washes out (over-exposure), > 1 crushes the darks (dusk)
    shadows_l: tuple[tuple[tuple[float, float], ...], ...] = ()  # polygons on the deck (pad frame L) the sun does not reach

    @property
    def shadow_factor(self) -> float:
        """Brightness in a hard shadow relative to sunlit ground: only the diffuse sky is left."""
        direct = max(0.0, math.sin(self.sun_elevation_rad))
        lit = self.ambient + (1.0 - self.ambient) * direct
        return self.ambient / lit if lit > 0 else 1.0

    @property
    def brightness(self) -> float:
        direct = max(0.0, math.sin(self.sun_elevation_rad))
        return self.exposure * (self.ambient + (1.0 - self.ambient) * direct)


@dataclass(frozen=True)
class CameraEffects:
    """Sensor effects applied after the optics. Defaults are mild and realistic."""

    noise_sigma: float = 1.5  # DN, per channel
    blur_px: tuple[float, float] = (0.0, 0.0)  # image-plane motion during the exposure (dx, dy) in pixels
    noise_bank: int = 4  # how many pre-drawn noise frames to choose from (cost, not realism)


@dataclass(frozen=True)
class Occluder:
    """A flat object lying on the deck (a tarp, a person's shadow...), a polygon in the pad frame."""

    polygon_l: tuple[tuple[float, float], ...]
    colour_bgr: tuple[int, int, int] = (30, 30, 30)


# --------------------------------------------------------------------------- textures


def _coverage(signed_distance: np.ndarray, texel: float) -> np.ndarray:
    """Fraction of a texel inside a shape (distance < 0 inside): exact for straight edges."""
    return np.clip(0.5 - signed_distance / texel, 0.0, 1.0)


def _box_sdf(x: np.ndarray, y: np.ndarray, cx: float, cy: float, half_x: float, half_y: float) -> np.ndarray:
    return np.maximum(np.abs(x - cx) - half_x, np.abs(y - cy) - half_y)


def _triangle_sdf(x: np.ndarray, y: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Max of the signed distances to the three edge lines (exact near edges, which is what matters)."""
    centroid = vertices.mean(axis=0)
    result = None
    for i in range(3):
        p, q = vertices[i], vertices[(i + 1) % 3]
        edge = q - p
        normal = np.array([edge[1], -edge[0]]) / np.hypot(*edge)
        if normal @ (centroid - p) > 0:
            normal = -normal  # outward
        d = (x - p[0]) * normal[0] + (y - p[1]) * normal[1]
        result = d if result is None else np.maximum(result, d)
    return result


def pad_texture(pad: PadGeometry, texel_size: float, half_extent: float, background: np.ndarray | None = None) -> np.ndarray:
    """The helipad as seen from above (nose = +x_L at the top, +y_L to the left), BGR uint8.

    Texel (u, v) is centred at x = half_extent - (v + 0.5)·s, y = half_extent - (u + 0.5)·s.
    Shapes use exact edge coverage so their edges sit where SPEC §2 says to a fraction of a texel.
    """
    n = int(round(2 * half_extent / texel_size))
    centres = half_extent - (np.arange(n, dtype=np.float64) + 0.5) * texel_size
    x = centres[:, None]  # rows
    y = centres[None, :]  # columns
    x, y = np.broadcast_arrays(x, y)
    radius = np.hypot(x, y)
    colours = pad.colours
    out = np.empty((n, n, 3), np.float32)
    out[:] = background if background is not None else (96, 96, 96)

    def paint(alpha: np.ndarray, bgr: tuple[int, int, int]) -> None:
        a = alpha[..., None].astype(np.float32)
        out[:] = out * (1.0 - a) + np.asarray(bgr, np.float32) * a

    paint(_coverage(radius - pad.disc_radius, texel_size), colours.green.to_bgr())
    ring = np.abs(radius - pad.ring_radius) - pad.ring_width / 2
    arrow = _triangle_sdf(x, y, pad.arrow_triangle)
    paint(_coverage(np.minimum(ring, arrow), texel_size), colours.orange.to_bgr())
    legs = [
        _box_sdf(x, y, 0.0, side * pad.h_leg_offset_y, pad.h_leg_length_x / 2, pad.h_leg_width_y / 2) for side in (1, -1)
    ]
    bar = _box_sdf(x, y, 0.0, 0.0, pad.h_bar_width_x / 2, pad.h_bar_length_y / 2)
    paint(_coverage(np.minimum(np.minimum(legs[0], legs[1]), bar), texel_size), colours.white.to_bgr())
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _deck_texture(deck: DeckSpec, keep_clear: tuple[float, float, float]) -> np.ndarray:
    """Non-slip grey deck with a yellow perimeter line; texel (u, v) ↔ deck x down the rows from the bow."""
    rng = np.random.default_rng(deck.seed)
    rows = int(round(deck.length / deck.texel_size))
    cols = int(round(deck.width / deck.texel_size))
    rows, cols = rows + rows % 2, cols + cols % 2
    base = np.empty((rows, cols, 3), np.float32)
    base[:] = deck.colour_bgr
    # Low-frequency wear plus fine grain: enough texture for optical flow, like a real deck.
    wear = cv2.resize(rng.normal(0.0, 1.0, (max(2, rows // 80), max(2, cols // 80))).astype(np.float32), (cols, rows), interpolation=cv2.INTER_CUBIC)
    grain = cv2.GaussianBlur(rng.normal(0.0, 1.0, (rows, cols)).astype(np.float32), (0, 0), 0.8)
    base += (deck.grain * 0.8 * wear + deck.grain * grain)[..., None]
    line = max(1, int(round(0.10 / deck.texel_size)))
    inset = max(1, int(round(0.30 / deck.texel_size)))
    # Markings drawn anti-aliased into a coverage mask (cv2 anti-aliases only 8-bit images), then blended.
    mask = np.zeros((rows, cols), np.uint8)
    cv2.rectangle(mask, (inset, inset), (cols - 1 - inset, rows - 1 - inset), 255, line, cv2.LINE_AA)
    # Touch-down circle around the pad, as on real helidecks.
    cx = (deck.width / 2 - deck.pad_offset[1]) / deck.texel_size - 0.5
    cy = (deck.length / 2 - deck.pad_offset[0]) / deck.texel_size - 0.5
    circle_r = keep_clear[2] + 0.6
    cv2.circle(mask, (int(round(cx * 16)), int(round(cy * 16))), int(round(circle_r / deck.texel_size * 16)), 255, line, cv2.LINE_AA, 4)
    alpha = (mask.astype(np.float32) / 255.0)[..., None]
    base = base * (1.0 - alpha) + np.asarray(deck.line_colour_bgr, np.float32) * alpha
    return np.clip(base, 0, 255).astype(np.uint8)


def _sea_texture(sea: SeaSpec) -> np.ndarray:
    """A periodic wave field (sum of tiled sinusoids) shaded with a little foam."""
    rng = np.random.default_rng(sea.seed)
    n = int(round(sea.tile_size / sea.texel_size))
    n += n % 2
    coords = np.arange(n, dtype=np.float32) / n * 2 * np.pi
    u, v = np.meshgrid(coords, coords)
    height = np.zeros((n, n), np.float32)
    for _ in range(14):
        ku, kv = rng.integers(-9, 10, size=2)
        if ku == 0 and kv == 0:
            continue
        k = math.hypot(ku, kv)
        height += (1.0 / k) * np.cos(ku * u + kv * v + rng.uniform(0, 2 * np.pi)).astype(np.float32)
    height /= np.abs(height).max()
    slope = np.gradient(height, axis=1) * n / 40.0
    out = np.empty((n, n, 3), np.float32)
    out[:] = sea.colour_bgr
    out += (sea.wave_contrast * (0.6 * height + slope))[..., None]
    foam = np.clip((height - 0.75) / 0.25, 0.0, 1.0)[..., None]
    out = out * (1 - 0.6 * foam) + np.asarray(sea.foam_bgr, np.float32) * 0.6 * foam
    return np.clip(out, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- the scene


@dataclass
class Scene:
    """Pre-built textures of one world; :meth:`render` draws the bottom camera's view of it."""

    pad: PadGeometry
    deck: DeckSpec
    sea: SeaSpec
    pad_mip: MipTexture
    deck_mip: MipTexture
    sea_mip: MipTexture
    pad_half_extent: float
    _noise_cache: dict[tuple[int, int, float, int], tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    _backgrounds: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)

    @staticmethod
    def build(
        pad: PadGeometry,
        deck: DeckSpec | None = None,
        sea: SeaSpec | None = None,
        *,
        pad_texel_size: float = 0.0005,
    ) -> "Scene":
        """Build every texture once (about a second); rendering then costs a few milliseconds."""
        deck = deck or DeckSpec()
        sea = sea or SeaSpec()
        margin = 0.03
        # Side a multiple of 64 texels so six halvings stay exact.
        side = int(math.ceil(2 * (pad.disc_radius + margin) / pad_texel_size / 64.0)) * 64
        half = side * pad_texel_size / 2
        deck_tex = _deck_texture(deck, (0.0, 0.0, pad.disc_radius))
        # Deck texel (u, v) centre: x = x_bow - (v + .5)s, y = y_port - (u + .5)s, relative to the pad.
        x_bow = deck.length / 2 - deck.pad_offset[0]
        y_port = deck.width / 2 - deck.pad_offset[1]
        deck_mip = MipTexture.build(
            deck_tex, deck.texel_size, (x_bow - 0.5 * deck.texel_size, y_port - 0.5 * deck.texel_size), (0.0, -1.0), (-1.0, 0.0)
        )
        # The pad square's corners show the very deck texture beneath, so no seam shows.
        background = _resample_deck(deck_tex, deck, x_bow, y_port, half, side)
        pad_tex = pad_texture(pad, pad_texel_size, half, background)
        pad_mip = MipTexture.build(pad_tex, pad_texel_size, (half - 0.5 * pad_texel_size, half - 0.5 * pad_texel_size), (0.0, -1.0), (-1.0, 0.0))
        return Scene(pad, deck, sea, pad_mip, deck_mip, _sea_mip(sea), half)

    def with_sea(self, sea: SeaSpec) -> "Scene":
        """The same deck and pad under another sea: only the sea's texture is built (the pad's takes most of a
        second, and a study draws the sea per run); the sensor-noise bank is shared too."""
        if sea == self.sea:
            return self
        return Scene(self.pad, self.deck, sea, self.pad_mip, self.deck_mip, _sea_mip(sea), self.pad_half_extent, self._noise_cache)

    def render(
        self,
        camera: CameraModel,
        body_position_L: np.ndarray,
        r_lb: np.ndarray,
        *,
        time_s: float = 0.0,
        lighting: Lighting | None = None,
        effects: CameraEffects | None = None,
        sea_plane: PlanePose | None = None,
        occluders: Sequence[Occluder] = (),
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """The bottom camera's BGR image for a body pose in the pad frame L.

        ``sea_plane`` is the calm sea surface in L (default: level, ``freeboard``
        below the deck); the ship's roll and pitch tilt it. Noise needs ``rng``
        (no rng → no noise), so results are reproducible from a seed.
        """
        lighting = lighting or Lighting()
        effects = effects or CameraEffects()
        r_lc, centre = camera_pose(camera, body_position_L, r_lb)
        image = self._background(camera)
        deck_plane = PlanePose.horizontal(0.0)
        # Skip planes hidden behind nearer ones: each warp costs about a millisecond.
        view = _view_on_plane(camera, r_lc, centre, deck_plane)
        deck_half = (self.deck.length / 2, self.deck.width / 2)
        deck_centre = (-self.deck.pad_offset[0], -self.deck.pad_offset[1])
        if not _covers(view, deck_centre, deck_half):
            sea_plane = sea_plane or PlanePose.horizontal(-self.deck.freeboard)
            self._draw_sea(image, camera, r_lc, centre, sea_plane, time_s)
        layers = [(self.pad_mip, (0.0, 0.0))]
        if not _covers(view, (0.0, 0.0), (self.pad_half_extent, self.pad_half_extent)):
            layers.insert(0, (self.deck_mip, (0.0, 0.0)))
        if centre[2] <= 1e-3:
            layers = []  # the camera is below the deck (in the water beside the ship): only the sea is in view
        for mip, point in layers:
            level = mip.level_for(_footprint(camera, r_lc, centre, deck_plane, np.array(point)))
            render_textured_plane(image, mip.levels[level], mip.texel_to_plane(level), deck_plane, camera, r_lc, centre)
        if lighting.shadows_l and lighting.shadow_factor < 1.0:
            self._shade(image, camera, r_lc, centre, lighting)
        for occluder in occluders:
            self._draw_occluder(image, camera, r_lc, centre, occluder)
        return self.apply_effects(image, camera, r_lc, lighting, effects, rng)

    # -- pieces

    def _background(self, camera: CameraModel) -> np.ndarray:
        """A fresh image filled with the sea colour (for rays that miss every plane)."""
        key = (camera.height, camera.width)
        template = self._backgrounds.get(key)
        if template is None:
            template = np.full((camera.height, camera.width, 3), self.sea.colour_bgr, np.uint8)
            self._backgrounds[key] = template
        return template.copy()

    def _draw_sea(self, image: np.ndarray, camera: CameraModel, r_lc: np.ndarray, centre: np.ndarray, plane: PlanePose, time_s: float) -> None:
        # The visible sea must lie in front of the camera; a steep tilt could show the sky, which we do not model.
        mip = self.sea_mip
        level = mip.level_for(_footprint(camera, r_lc, centre, plane, np.zeros(2)))
        # Put the camera's foot point in the middle tile, so texel indices stay small and the view inside.
        foot = plane.rotation.T @ (centre - plane.origin)
        drift = np.asarray(self.sea.drift_velocity) * time_s
        tile = self.sea.tile_size
        shift = np.floor((foot[:2] - drift) / tile) * tile - tile
        texel_to_plane = mip.texel_to_plane(level).copy()
        texel_to_plane[:2, 2] += shift + drift
        render_textured_plane(image, mip.levels[level], texel_to_plane, plane, camera, r_lc, centre, border="wrap")

    def _draw_occluder(self, image: np.ndarray, camera: CameraModel, r_lc: np.ndarray, centre: np.ndarray, occluder: Occluder) -> None:
        points = np.array([[x, y, 0.0] for x, y in occluder.polygon_l])
        in_camera = (points - centre) @ r_lc
        if np.any(in_camera[:, 2] <= 1e-3):
            return
        projected, _ = cv2.projectPoints(in_camera, np.zeros(3), np.zeros(3), camera.matrix, camera.dist_coeffs)
        cv2.fillPoly(image, [np.round(projected.reshape(-1, 2) * 16).astype(np.int32)], occluder.colour_bgr, cv2.LINE_AA, 4)

    def _shade(self, image: np.ndarray, camera: CameraModel, r_lc: np.ndarray, centre: np.ndarray, lighting: Lighting) -> None:
        """Hard-edged shadows (a mast, a railing, the drone's own) cast on the deck: only the sky light is left there."""
        mask = np.zeros(image.shape[:2], np.uint8)
        for polygon in lighting.shadows_l:
            points = np.array([[x, y, 0.0] for x, y in polygon])
            in_camera = (points - centre) @ r_lc
            if np.any(in_camera[:, 2] <= 1e-3):
                continue
            projected, _ = cv2.projectPoints(in_camera, np.zeros(3), np.zeros(3), camera.matrix, camera.dist_coeffs)
            cv2.fillPoly(mask, [np.round(projected.reshape(-1, 2) * 16).astype(np.int32)], 255, cv2.LINE_AA, 4)
        if not mask.any():
            return
        shade = 1.0 - (1.0 - lighting.shadow_factor) * (mask.astype(np.float32) / 255.0)
        image[:] = np.clip(image.astype(np.float32) * shade[..., None], 0, 255).astype(np.uint8)

    def apply_effects(
        self, image: np.ndarray, camera: CameraModel, r_lc: np.ndarray, lighting: Lighting, effects: CameraEffects, rng: np.random.Generator | None
    ) -> np.ndarray:
        """Exposure, glare, motion blur and sensor noise on a rendered image (``r_lc`` places the sun's glint)."""
        gain = lighting.brightness
        if lighting.gamma != 1.0:
            image = cv2.LUT(image, _tone_curve(gain, lighting.tint_bgr, lighting.gamma))
        elif lighting.tint_bgr != (1.0, 1.0, 1.0):
            image = cv2.transform(image, np.diag(np.asarray(lighting.tint_bgr, dtype=np.float64) * gain))  # saturates to uint8
        elif abs(gain - 1.0) > 1e-6:
            image = cv2.convertScaleAbs(image, alpha=gain)
        if lighting.glare > 0:
            self._add_glare(image, camera, r_lc, lighting)
        bx, by = effects.blur_px
        length = math.hypot(bx, by)
        if length >= 1.0:
            image = _motion_blur(image, bx, by)
        if effects.noise_sigma > 0 and rng is not None:
            image = self._add_noise(image, effects, rng)
        return image

    def _add_glare(self, image: np.ndarray, camera: CameraModel, r_lc: np.ndarray, lighting: Lighting) -> None:
        el, az = lighting.sun_elevation_rad, lighting.sun_azimuth_rad
        # The mirror image of the sun: the direction the camera must look to see its reflection.
        seen = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)])
        ray = r_lc.T @ seen
        if ray[2] <= 1e-3:
            return
        u = camera.fx * ray[0] / ray[2] + camera.cx
        v = camera.fy * ray[1] / ray[2] + camera.cy
        r = lighting.glare_radius_px
        x0, x1 = int(max(0, u - 3 * r)), int(min(camera.width, u + 3 * r + 1))
        y0, y1 = int(max(0, v - 3 * r)), int(min(camera.height, v + 3 * r + 1))
        if x0 >= x1 or y0 >= y1:
            return
        ys, xs = np.ogrid[y0:y1, x0:x1]
        blob = (lighting.glare * np.exp(-((xs - u) ** 2 + (ys - v) ** 2) / (2 * r * r))).astype(np.float32)
        patch = image[y0:y1, x0:x1].astype(np.float32) + blob[..., None]
        image[y0:y1, x0:x1] = np.clip(patch, 0, 255).astype(np.uint8)

    def _add_noise(self, image: np.ndarray, effects: CameraEffects, rng: np.random.Generator) -> np.ndarray:
        h, w = image.shape[:2]
        key = (h, w, effects.noise_sigma, effects.noise_bank)
        bank = self._noise_cache.get(key)
        if bank is None:
            # Pre-drawn noise (from a fixed seed) and a random window per frame: cheap and still reproducible.
            bank_rng = np.random.default_rng(12345)
            noise = bank_rng.normal(0.0, effects.noise_sigma, (effects.noise_bank, h + 32, w + 32, 3))
            bank = (np.clip(noise, 0, 255).astype(np.uint8), np.clip(-noise, 0, 255).astype(np.uint8))
            while len(self._noise_cache) >= _NOISE_BANKS_KEPT:
                self._noise_cache.pop(next(iter(self._noise_cache)))  # the oldest: drawn again from its seed if needed
            self._noise_cache[key] = bank
        k = int(rng.integers(effects.noise_bank))
        dy, dx = (int(i) for i in rng.integers(0, 32, size=2))
        plus = bank[0][k, dy : dy + h, dx : dx + w]
        minus = bank[1][k, dy : dy + h, dx : dx + w]
        return cv2.subtract(cv2.add(image, plus), minus)


def _view_on_plane(camera: CameraModel, r_lc: np.ndarray, centre: np.ndarray, plane: PlanePose) -> np.ndarray | None:
    """Where the rays through the image border meet a plane (plane coordinates), or None if some miss it.

    Border points along every edge (not only corners), so distortion's curved
    edges are covered too; the footprint of a convex border is then inside any
    rectangle that contains all of them.
    """
    w, h = camera.width, camera.height
    ts = np.linspace(0.0, 1.0, 5)
    border = np.concatenate(
        [np.stack([ts * w - 0.5, np.full(5, -0.5)], 1), np.stack([np.full(5, w - 0.5), ts * h - 0.5], 1),
         np.stack([ts * w - 0.5, np.full(5, h - 0.5)], 1), np.stack([np.full(5, -0.5), ts * h - 0.5], 1)]
    )
    rays = cv2.undistortPoints(border.reshape(-1, 1, 2), camera.matrix, camera.dist_coeffs).reshape(-1, 2)
    directions_l = np.column_stack((rays, np.ones(len(rays)))) @ r_lc.T
    normal = plane.rotation[:, 2]
    denominators = directions_l @ normal
    height = float(normal @ (centre - plane.origin))
    if height <= 0 or np.any(denominators >= -1e-9):
        return None
    distances = -height / denominators
    points = centre + directions_l * distances[:, None] - plane.origin
    return points @ plane.rotation[:, :2]


def _covers(view: np.ndarray | None, centre: tuple[float, float], half: tuple[float, float]) -> bool:
    """True when the whole view lies inside the rectangle (with a small margin for rounding)."""
    if view is None:
        return False
    margin = 0.02
    return bool(
        np.all(np.abs(view[:, 0] - centre[0]) < half[0] - margin) and np.all(np.abs(view[:, 1] - centre[1]) < half[1] - margin)
    )


def _sea_mip(sea: SeaSpec) -> MipTexture:
    # 3×3 tiles of the periodic sea: the view then stays inside the texture (wrapping pixel by pixel is slow).
    sea_tex = np.tile(_sea_texture(sea), (3, 3, 1))
    return MipTexture.build(sea_tex, sea.texel_size, (0.5 * sea.texel_size, 0.5 * sea.texel_size), min_side=64)


def _resample_deck(deck_tex: np.ndarray, deck: DeckSpec, x_bow: float, y_port: float, half: float, side: int) -> np.ndarray:
    """The deck texture resampled onto the pad texture's grid (bilinear)."""
    s = 2 * half / side
    centres = half - (np.arange(side) + 0.5) * s
    # deck texel v = (x_bow - x)/ds - 0.5, u = (y_port - y)/ds - 0.5
    v = ((x_bow - centres) / deck.texel_size - 0.5).astype(np.float32)
    u = ((y_port - centres) / deck.texel_size - 0.5).astype(np.float32)
    map_v, map_u = np.meshgrid(v, u, indexing="ij")
    return cv2.remap(deck_tex, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float32)


def _tone_curve(gain: float, tint_bgr: tuple[float, float, float], gamma: float) -> np.ndarray:
    """Per-channel 8-bit look-up table: exposure and the light's colour gains, clipped like a sensor, then the tone curve."""
    levels = np.arange(256, dtype=np.float64) / 255.0
    table = np.stack([255.0 * np.clip(levels * gain * g, 0.0, 1.0) ** gamma for g in tint_bgr], axis=1)
    return np.clip(np.rint(table), 0, 255).astype(np.uint8).reshape(256, 1, 3)


def _motion_blur(image: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """Average along the image motion during the exposure (a line kernel)."""
    length = int(math.ceil(math.hypot(dx, dy)))
    size = 2 * length + 1
    kernel = np.zeros((size, size), np.float32)
    cv2.line(kernel, (int(round(length - dx / 2)), int(round(length - dy / 2))), (int(round(length + dx / 2)), int(round(length + dy / 2))), 1.0, 1, cv2.LINE_AA)
    total = float(kernel.sum())
    if total <= 0:
        return image
    return cv2.filter2D(image, -1, kernel / total)
