"""The printable helipad as vector primitives, drawn from the same :class:`PadGeometry` the estimator uses.

Printing from the configuration (never from a separate artwork file) means the
sticker and the estimator can never disagree about a dimension. The drawing is
a flat list of shapes in *page millimetres* (origin top-left, u right, v down,
as SVG and a printed sheet are read) in painter's order, plus annotations that
sit outside the disc: a scale bar to check the print and the arrow's meaning.

Top view with the arrow pointing up the page: +x_L is page up, +y_L is page
left (y is "left" in the FLU pad frame). So ``u = cu - k*y`` and ``v = cv - k*x``
with ``k`` millimetres of print per metre of pad.

The serialisers (SVG, PDF, PNG) only translate these primitives, so they all
print the same thing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from estimation.geometry import PadGeometry

Rgb = tuple[int, int, int]
PointMm = tuple[float, float]

BLACK: Rgb = (0, 0, 0)
GREY: Rgb = (128, 128, 128)

MARGIN_MM = 15.0  # clear paper around the disc so its edge contrasts with the surroundings
CAPTION_BAND_MM = 44.0  # below the disc: scale bar and captions
HEADER_BAND_MM = 22.0  # above the disc: the bow marker
SCALE_BAR_MM = 100.0


@dataclass(frozen=True, slots=True)
class Disc:
    """A filled circle."""

    name: str
    centre: PointMm
    radius: float
    rgb: Rgb


@dataclass(frozen=True, slots=True)
class Annulus:
    """A filled ring between two concentric circles (the orange ring)."""

    name: str
    centre: PointMm
    inner_radius: float
    outer_radius: float
    rgb: Rgb


@dataclass(frozen=True, slots=True)
class Polygon:
    """A filled simple polygon (the arrowhead, the H, the scale bar's blocks)."""

    name: str
    points: tuple[PointMm, ...]
    rgb: Rgb


@dataclass(frozen=True, slots=True)
class Line:
    """A stroked straight segment (ticks, the bow marker's shaft)."""

    start: PointMm
    end: PointMm
    width: float
    rgb: Rgb = BLACK


@dataclass(frozen=True, slots=True)
class Text:
    """One line of text; ``position`` is the baseline's start (anchor ``start``) or centre (``middle``)."""

    position: PointMm
    size: float
    text: str
    anchor: str = "middle"
    rgb: Rgb = BLACK


Shape = Disc | Annulus | Polygon


@dataclass(frozen=True, slots=True)
class PadDrawing:
    """A whole page: the pad's shapes, then annotations, in page millimetres."""

    width: float
    height: float
    centre: PointMm  # where the pad's origin lands on the page
    mm_per_metre: float  # print millimetres per metre of configured pad
    shapes: tuple[Shape, ...]
    lines: tuple[Line, ...] = field(default=())
    texts: tuple[Text, ...] = field(default=())

    def to_page(self, points_l: np.ndarray) -> np.ndarray:
        """Pad-frame metres (…, 2) → page millimetres (…, 2)."""
        p = np.asarray(points_l, dtype=float)
        u = self.centre[0] - self.mm_per_metre * p[..., 1]
        v = self.centre[1] - self.mm_per_metre * p[..., 0]
        return np.stack([u, v], axis=-1)

    def to_pad(self, points_mm: np.ndarray) -> np.ndarray:
        """Page millimetres (…, 2) → pad-frame metres (…, 2)."""
        p = np.asarray(points_mm, dtype=float)
        x = (self.centre[1] - p[..., 1]) / self.mm_per_metre
        y = (self.centre[0] - p[..., 0]) / self.mm_per_metre
        return np.stack([x, y], axis=-1)

    @property
    def disc(self) -> Disc:
        return next(s for s in self.shapes if isinstance(s, Disc) and s.name == "disc")


def scaled_geometry(geometry: PadGeometry, diameter_mm: float) -> PadGeometry:
    """The same pad scaled uniformly so the green disc measures ``diameter_mm``.

    A printed pad of another size needs the estimator configured with exactly
    this geometry; the ``pad`` command writes it next to the print.
    """
    if not diameter_mm > 0:
        raise ValueError(f"diameter must be positive, got {diameter_mm} mm")
    factor = diameter_mm / 1000.0 / (2.0 * geometry.disc_radius)
    lengths = ("disc_radius", "ring_radius", "ring_width", "h_bar_length_y", "h_bar_width_x",
               "h_leg_width_y", "h_leg_length_x", "h_leg_offset_y")
    points = ("arrow_apex", "arrow_base_left", "arrow_base_right")
    update: dict[str, object] = {name: getattr(geometry, name) * factor for name in lengths}
    update.update({name: tuple(c * factor for c in getattr(geometry, name)) for name in points})
    return PadGeometry.model_validate({**geometry.model_dump(), **update})


def h_outline(geometry: PadGeometry) -> np.ndarray:
    """The letter H as one 12-vertex polygon in the pad frame (metres), counter-clockwise seen from above."""
    xl = geometry.h_leg_length_x / 2  # legs' half length along x
    xb = geometry.h_bar_width_x / 2  # bar's half width along x
    yo = geometry.h_leg_offset_y + geometry.h_leg_width_y / 2  # legs' outer edge |y|
    yi = geometry.h_leg_offset_y - geometry.h_leg_width_y / 2  # legs' inner edge |y| (where the bar joins)
    return np.array([
        [xl, yo], [-xl, yo], [-xl, yi], [-xb, yi], [-xb, -yi], [-xl, -yi],
        [-xl, -yo], [xl, -yo], [xl, -yi], [xb, -yi], [xb, yi], [xl, yi],
    ])


def _rgb(colour) -> Rgb:
    b, g, r = colour.to_bgr()
    return (r, g, b)


def _points(drawing_to_page, points_l: np.ndarray) -> tuple[PointMm, ...]:
    return tuple((float(u), float(v)) for u, v in drawing_to_page(points_l))


def draw_pad(geometry: PadGeometry, diameter_mm: float | None = None) -> PadDrawing:
    """Lay out one page with the pad at true scale (``diameter_mm`` defaults to the configured disc).

    ``diameter_mm`` scales every dimension uniformly; the returned drawing's
    ``mm_per_metre`` says by how much (1000 at true scale).
    """
    diameter = 2000.0 * geometry.disc_radius if diameter_mm is None else float(diameter_mm)
    if not diameter > 0:
        raise ValueError(f"diameter must be positive, got {diameter_mm} mm")
    k = diameter / (2.0 * geometry.disc_radius)
    radius_mm = diameter / 2.0
    width = diameter + 2 * MARGIN_MM
    height = HEADER_BAND_MM + diameter + 2 * MARGIN_MM + CAPTION_BAND_MM
    centre = (width / 2.0, HEADER_BAND_MM + MARGIN_MM + radius_mm)
    page = PadDrawing(width=width, height=height, centre=centre, mm_per_metre=k, shapes=())

    colours = geometry.colours
    shapes: list[Shape] = [
        Disc("disc", centre, radius_mm, _rgb(colours.green)),
        Annulus("ring", centre, k * (geometry.ring_radius - geometry.ring_width / 2),
                k * (geometry.ring_radius + geometry.ring_width / 2), _rgb(colours.orange)),
        Polygon("arrow", _points(page.to_page, geometry.arrow_triangle), _rgb(colours.orange)),
        Polygon("h", _points(page.to_page, h_outline(geometry)), _rgb(colours.white)),
    ]
    lines, texts = _annotations(page, geometry, diameter)
    blocks = _scale_bar_blocks(page)
    return PadDrawing(width=width, height=height, centre=centre, mm_per_metre=k,
                      shapes=tuple(shapes + blocks), lines=tuple(lines), texts=tuple(texts))


def _scale_bar_top(page: PadDrawing) -> float:
    """The scale bar sits under the captions, which start 8 mm below the disc."""
    return page.height - MARGIN_MM - CAPTION_BAND_MM + 26.0


def _scale_bar_blocks(page: PadDrawing) -> list[Shape]:
    """A 100 mm bar of alternating 10 mm black/white blocks below the disc."""
    u0 = page.width / 2.0 - SCALE_BAR_MM / 2.0
    v0 = _scale_bar_top(page)
    blocks: list[Shape] = []
    for i in range(0, int(SCALE_BAR_MM // 10), 2):
        a = u0 + 10.0 * i
        blocks.append(Polygon(f"scale{i}", ((a, v0), (a + 10.0, v0), (a + 10.0, v0 + 3.0), (a, v0 + 3.0)), BLACK))
    return blocks


def _annotations(page: PadDrawing, geometry: PadGeometry, diameter: float) -> tuple[list[Line], list[Text]]:
    lines: list[Line] = []
    texts: list[Text] = []
    cu = page.width / 2.0
    # Bow marker above the disc, in line with the arrowhead.
    top = page.centre[1] - diameter / 2.0 - MARGIN_MM
    lines.append(Line((cu, top), (cu, top - 12.0), 1.2))
    lines.append(Line((cu, top - 12.0), (cu - 4.0, top - 7.0), 1.2))
    lines.append(Line((cu, top - 12.0), (cu + 4.0, top - 7.0), 1.2))
    texts.append(Text((cu + 8.0, top - 4.0), 5.0, "BOW  (+x of the pad frame)", anchor="start"))
    # Scale bar frame and ticks under the disc.
    u0 = cu - SCALE_BAR_MM / 2.0
    v0 = _scale_bar_top(page)
    lines.append(Line((u0, v0), (u0 + SCALE_BAR_MM, v0), 0.25))
    lines.append(Line((u0, v0 + 3.0), (u0 + SCALE_BAR_MM, v0 + 3.0), 0.25))
    for i in range(int(SCALE_BAR_MM // 10) + 1):
        u = u0 + 10.0 * i
        lines.append(Line((u, v0 - 1.5), (u, v0 + 4.5), 0.25))
    texts.append(Text((cu, v0 + 9.0), 3.5, f"{SCALE_BAR_MM:.0f} mm: measure this bar after printing; it must be exactly {SCALE_BAR_MM:.0f} mm"))
    first = page.centre[1] + diameter / 2.0 + 8.0
    texts.append(Text((cu, first), 4.5, "The orange arrow points to the ship's bow: mount the pad with the arrow facing forward."))
    texts.append(Text((cu, first + 6.5), 3.5,
                      f"Green disc {diameter:.0f} mm (configured pad.disc_radius = {diameter / 2000.0:.4f} m). "
                      "Print at 100 % (no 'fit to page')."))
    # White paper left around the disc reads as the H's white and confuses the vision.
    texts.append(Text((cu, first + 12.0), 3.5, "Cut along the edge of the green disc and lay it on a plain, non-white surface."))
    return lines, texts


def circle_bezier(centre: PointMm, radius: float, segments: int = 8) -> list[tuple[PointMm, PointMm, PointMm, PointMm]]:
    """A circle as cubic Bézier arcs (for PDF, which has no circle operator).

    Eight arcs keep the radial error below 5e-6 of the radius (4 µm on a 780 mm disc).
    """
    step = 2.0 * math.pi / segments
    handle = 4.0 / 3.0 * math.tan(step / 4.0) * radius
    cu, cv = centre
    arcs = []
    for i in range(segments):
        a0, a1 = i * step, (i + 1) * step
        p0 = (cu + radius * math.cos(a0), cv + radius * math.sin(a0))
        p3 = (cu + radius * math.cos(a1), cv + radius * math.sin(a1))
        p1 = (p0[0] - handle * math.sin(a0), p0[1] + handle * math.cos(a0))
        p2 = (p3[0] + handle * math.sin(a1), p3[1] - handle * math.cos(a1))
        arcs.append((p0, p1, p2, p3))
    return arcs


def rasterise(drawing: PadDrawing, px_per_mm: float, supersample: int = 4) -> np.ndarray:
    """Render the page to an 8-bit BGR image (OpenCV order), anti-aliased.

    Each shape is filled into a coverage mask at ``supersample`` times the
    resolution and area-averaged down, so edges carry fractional coverage the
    way a scanned print would, without a dependency on a vector rasteriser.
    """
    import cv2

    if not px_per_mm > 0:
        raise ValueError(f"px_per_mm must be positive, got {px_per_mm}")
    width = max(1, round(drawing.width * px_per_mm))
    height = max(1, round(drawing.height * px_per_mm))
    scale = px_per_mm * supersample
    shift = 4  # cv2 sub-pixel bits for exact edge placement
    fixed = float(1 << shift)
    image = np.full((height, width, 3), 255.0, dtype=np.float32)

    def to_fixed(points: np.ndarray) -> np.ndarray:
        # +0.5 px: page coordinates measure from pixel edges, cv2 from pixel centres.
        return np.round((np.asarray(points) * scale - 0.5) * fixed).astype(np.int32)

    for shape in drawing.shapes:
        # Rasterise each shape only inside its own bounding box (pixels of the final image).
        lo, hi = _bounds(shape)
        c0, r0 = max(0, int(lo[0] * px_per_mm) - 1), max(0, int(lo[1] * px_per_mm) - 1)
        c1, r1 = min(width, int(hi[0] * px_per_mm) + 2), min(height, int(hi[1] * px_per_mm) + 2)
        if c1 <= c0 or r1 <= r0:
            continue
        origin = np.array([c0, r0], dtype=float) / px_per_mm
        mask = np.zeros(((r1 - r0) * supersample, (c1 - c0) * supersample), dtype=np.uint8)
        # Circles as fine polygons: cv2.circle approximates large circles by 5° chords (0.4 mm on this disc).
        # cv2 fills every sample pixel an edge rounds to, half a sample too much on each side on
        # average, so outlines are inset by half a sample first (``inset``, in mm).
        inset = 0.5 / scale
        if isinstance(shape, Disc):
            centre = np.asarray(shape.centre) - origin
            cv2.fillPoly(mask, [to_fixed(_circle_polygon(centre, shape.radius - inset, scale))], 255, cv2.LINE_8, shift)
        elif isinstance(shape, Annulus):
            centre = np.asarray(shape.centre) - origin
            cv2.fillPoly(mask, [to_fixed(_circle_polygon(centre, shape.outer_radius - inset, scale))], 255, cv2.LINE_8, shift)
            # Clearing the hole follows the same rule, so the hole is drawn half a sample smaller too.
            cv2.fillPoly(mask, [to_fixed(_circle_polygon(centre, shape.inner_radius - inset, scale))], 0, cv2.LINE_8, shift)
        else:
            cv2.fillPoly(mask, [to_fixed(_inset_polygon(np.asarray(shape.points) - origin, inset))], 255, cv2.LINE_8, shift)
        coverage = cv2.resize(mask, (c1 - c0, r1 - r0), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        colour = np.array(shape.rgb[::-1], dtype=np.float32)
        window = image[r0:r1, c0:c1]
        window += coverage[..., None] * (colour - window)
    out = np.clip(np.round(image), 0, 255).astype(np.uint8)
    for line in drawing.lines:
        p0 = tuple(int(c) for c in np.round(np.asarray(line.start) * px_per_mm * fixed))
        p1 = tuple(int(c) for c in np.round(np.asarray(line.end) * px_per_mm * fixed))
        cv2.line(out, p0, p1, line.rgb[::-1], max(1, round(line.width * px_per_mm)), cv2.LINE_AA, shift)
    for text in drawing.texts:
        _put_text(out, text, px_per_mm)
    return out


def _circle_polygon(centre: np.ndarray, radius_mm: float, px_per_mm: float, sagitta_px: float = 0.01) -> np.ndarray:
    """Vertices of a circle (page mm) whose chords stay within ``sagitta_px`` of the true arc."""
    radius_px = max(radius_mm * px_per_mm, 1.0)
    count = max(32, math.ceil(math.pi / math.acos(max(-1.0, 1.0 - sagitta_px / radius_px))))
    angles = np.arange(count) * (2.0 * math.pi / count)
    return np.asarray(centre) + radius_mm * np.column_stack([np.cos(angles), np.sin(angles)])


def _inset_polygon(points: np.ndarray, distance: float) -> np.ndarray:
    """Move every edge of a simple polygon inward by ``distance`` (mitred corners)."""
    p = np.asarray(points, dtype=float)
    area2 = float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
    edges = np.roll(p, -1, axis=0) - p
    normals = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    if area2 < 0:  # clockwise in these coordinates: the left normal points outward
        normals = -normals
    before, after = np.roll(normals, 1, axis=0), normals  # edges ending / starting at each vertex
    miter = (before + after) / (1.0 + np.sum(before * after, axis=1))[:, None]
    return p + distance * miter


def _bounds(shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """Page-millimetre bounding box of a filled shape."""
    if isinstance(shape, Disc | Annulus):
        r = shape.radius if isinstance(shape, Disc) else shape.outer_radius
        c = np.asarray(shape.centre)
        return c - r, c + r
    points = np.asarray(shape.points)
    return points.min(axis=0), points.max(axis=0)


def _put_text(image: np.ndarray, text: Text, px_per_mm: float) -> None:
    import cv2

    font = cv2.FONT_HERSHEY_SIMPLEX
    # Hershey fonts are ~21 units per cap height at scale 1 → size in px / 30 fits the em size.
    scale = text.size * px_per_mm / 30.0
    thickness = max(1, round(scale * 1.5))
    (w, _), _ = cv2.getTextSize(text.text, font, scale, thickness)
    u, v = text.position[0] * px_per_mm, text.position[1] * px_per_mm
    if text.anchor == "middle":
        u -= w / 2.0
    cv2.putText(image, text.text, (round(u), round(v)), font, scale, text.rgb[::-1], thickness, cv2.LINE_AA)
