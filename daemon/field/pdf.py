"""Serialise a :class:`PadDrawing` as PDF 1.4 vector paths, tiled on home-printer sheets.

Written by hand (a page is a few hundred path operators; no dependency is
worth it). A 780 mm pad does not fit any home printer, so ``sheet="A4"`` or
``"A3"`` cuts the page into overlapping tiles: every sheet keeps a blank
printer margin, its content window overlaps the neighbours' by
``overlap_mm``, crop marks show where to trim and overlap ticks where the next
sheet's edge goes. ``sheet="full"`` gives one page at full size for a print
shop. Content streams are left uncompressed so they can be read back.

Inside every page the CTM is set to millimetres with y down (the drawing's own
convention), so the drawing code is identical for every tile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from estimation.pad_drawing import Annulus, Disc, PadDrawing, Polygon, circle_bezier

PT_PER_MM = 72.0 / 25.4
SHEETS_MM: dict[str, tuple[float, float]] = {"A4": (210.0, 297.0), "A3": (297.0, 420.0)}
PRINTER_MARGIN_MM = 10.0
MARK_LENGTH_MM = 6.0


class PdfLayoutError(ValueError):
    """The requested sheet or overlap cannot tile the drawing."""


@dataclass(frozen=True, slots=True)
class Tile:
    """One sheet: which window of the drawing (mm) it shows, and where it sits in the grid."""

    row: int
    col: int
    rows: int
    cols: int
    sheet_width: float
    sheet_height: float
    window_u: float  # drawing mm at the content window's left edge
    window_v: float  # drawing mm at the content window's top edge
    window_width: float
    window_height: float


def _grid(length: float, window: float, overlap: float) -> tuple[int, float]:
    """Number of windows along one axis and the drawing coordinate of the first (centred)."""
    step = window - overlap
    count = max(1, math.ceil((length - overlap) / step))
    span = count * step + overlap
    return count, (length - span) / 2.0


def plan_tiles(drawing: PadDrawing, sheet: str, overlap_mm: float = 10.0) -> list[Tile]:
    """Tile the drawing on ``sheet`` sheets, portrait or landscape, whichever needs fewer."""
    if sheet == "full":
        return [Tile(0, 0, 1, 1, drawing.width, drawing.height, 0.0, 0.0, drawing.width, drawing.height)]
    if sheet not in SHEETS_MM:
        raise PdfLayoutError(f"unknown sheet {sheet!r}; choose one of A4, A3, full")
    short, long = SHEETS_MM[sheet]
    best: list[Tile] | None = None
    for sw, sh in ((short, long), (long, short)):
        ww, wh = sw - 2 * PRINTER_MARGIN_MM, sh - 2 * PRINTER_MARGIN_MM
        if not 0 <= overlap_mm < min(ww, wh) / 2:
            raise PdfLayoutError(f"overlap {overlap_mm} mm must lie in [0, {min(ww, wh) / 2:.0f}) mm for {sheet}")
        cols, u0 = _grid(drawing.width, ww, overlap_mm)
        rows, v0 = _grid(drawing.height, wh, overlap_mm)
        tiles = [Tile(r, c, rows, cols, sw, sh, u0 + c * (ww - overlap_mm), v0 + r * (wh - overlap_mm), ww, wh)
                 for r in range(rows) for c in range(cols)]
        if best is None or len(tiles) < len(best):
            best = tiles
    assert best is not None
    return best


def _n(value: float) -> str:
    return f"{value:.4f}".rstrip("0").rstrip(".") or "0"


def _colour(rgb: tuple[int, int, int], op: str) -> str:
    return f"{_n(rgb[0] / 255)} {_n(rgb[1] / 255)} {_n(rgb[2] / 255)} {op}"


def _circle_path(centre: tuple[float, float], radius: float) -> list[str]:
    arcs = circle_bezier(centre, radius)
    ops = [f"{_n(arcs[0][0][0])} {_n(arcs[0][0][1])} m"]
    for _, p1, p2, p3 in arcs:
        ops.append(f"{_n(p1[0])} {_n(p1[1])} {_n(p2[0])} {_n(p2[1])} {_n(p3[0])} {_n(p3[1])} c")
    ops.append("h")
    return ops


def _pdf_string(text: str) -> str:
    safe = text.encode("latin-1", "replace").decode("latin-1")
    return "(" + safe.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)") + ")"


def _text(u: float, v: float, size: float, text: str, anchor: str = "start") -> str:
    if anchor == "middle":
        u -= 0.5 * size * len(text) / 2.0  # Helvetica averages ~0.5 em per character
    # The page CTM flips y; the text matrix flips it back so glyphs stand upright.
    return f"BT /F1 {_n(size)} Tf 1 0 0 -1 {_n(u)} {_n(v)} Tm {_pdf_string(text)} Tj ET"


def drawing_ops(drawing: PadDrawing) -> list[str]:
    """Path operators for the whole drawing in drawing millimetres (y down)."""
    ops: list[str] = []
    for shape in drawing.shapes:
        ops.append(_colour(shape.rgb, "rg"))
        if isinstance(shape, Disc):
            ops += _circle_path(shape.centre, shape.radius) + ["f"]
        elif isinstance(shape, Annulus):
            ops += _circle_path(shape.centre, shape.outer_radius) + _circle_path(shape.centre, shape.inner_radius) + ["f*"]
        elif isinstance(shape, Polygon):
            (u0, v0), *rest = shape.points
            ops += [f"{_n(u0)} {_n(v0)} m"] + [f"{_n(u)} {_n(v)} l" for u, v in rest] + ["h", "f"]
    ops.append("1 J")
    for line in drawing.lines:
        ops += [_colour(line.rgb, "RG"), f"{_n(line.width)} w",
                f"{_n(line.start[0])} {_n(line.start[1])} m {_n(line.end[0])} {_n(line.end[1])} l S"]
    for text in drawing.texts:
        ops += [_colour(text.rgb, "rg"), _text(text.position[0], text.position[1], text.size, text.text, text.anchor)]
    return ops


def _marks(tile: Tile, overlap_mm: float) -> list[str]:
    """Crop marks at the window's corners and overlap ticks, all inside the printer margin."""
    m = PRINTER_MARGIN_MM
    left, top = m, m
    right, bottom = m + tile.window_width, m + tile.window_height
    gap, length = 1.0, min(MARK_LENGTH_MM, m - 2.0)
    ops = ["0 0 0 RG", "0.2 w", "0 J"]
    for u in (left, right):
        for v, sign in ((top, -1), (bottom, 1)):
            ops.append(f"{_n(u)} {_n(v + sign * gap)} m {_n(u)} {_n(v + sign * (gap + length))} l S")
    for v in (top, bottom):
        for u, sign in ((left, -1), (right, 1)):
            ops.append(f"{_n(u + sign * gap)} {_n(v)} m {_n(u + sign * (gap + length))} {_n(v)} l S")
    # Overlap ticks: where the neighbour's trimmed edge must lie when the sheets are taped together.
    ops.append("0.5 0.5 0.5 RG")
    if tile.col > 0:
        u = left + overlap_mm
        ops += [f"{_n(u)} {_n(top - gap)} m {_n(u)} {_n(top - gap - length)} l S",
                f"{_n(u)} {_n(bottom + gap)} m {_n(u)} {_n(bottom + gap + length)} l S"]
    if tile.row > 0:
        v = top + overlap_mm
        ops += [f"{_n(left - gap)} {_n(v)} m {_n(left - gap - length)} {_n(v)} l S",
                f"{_n(right + gap)} {_n(v)} m {_n(right + gap + length)} {_n(v)} l S"]
    label = (f"helideck pad - sheet row {tile.row + 1}/{tile.rows}, column {tile.col + 1}/{tile.cols}. "
             f"Print at 100 %. Trim the top and left edges at the crop marks; lay them on the previous sheets, "
             f"edge on the grey ticks ({overlap_mm:.0f} mm overlap).")
    ops += ["0 0 0 rg", _text(left, bottom + m - 3.0, 2.4, label)]
    return ops


def _overview(drawing: PadDrawing, tiles: list[Tile], overlap_mm: float) -> tuple[float, float, list[str]]:
    """A first page for home printers: the whole pad reduced, the sheets' grid and their order."""
    width, height = tiles[0].sheet_width, tiles[0].sheet_height
    m = PRINTER_MARGIN_MM
    top = m + 24.0
    scale = min((width - 2 * m) / drawing.width, (height - top - m) / drawing.height)
    u0 = (width - scale * drawing.width) / 2.0
    ops = ["0 0 0 rg",
           _text(m, m + 6.0, 6.0, "helideck landing pad - how to assemble"),
           _text(m, m + 12.0, 3.2, f"{len(tiles)} sheets, {tiles[0].rows} rows x {tiles[0].cols} columns. Print every sheet at 100 % "
                 "(no 'fit to page'); check the 100 mm scale bar."),
           _text(m, m + 17.0, 3.2, f"Trim each sheet's top and left edge at its crop marks and lay it over its neighbours "
                 f"({overlap_mm:.0f} mm overlap), edge on the grey ticks."),
           f"q {_n(scale)} 0 0 {_n(scale)} {_n(u0)} {_n(top)} cm"]
    ops += drawing_ops(drawing)
    ops += ["0.85 0 0 RG", f"{_n(0.6 / scale)} w"]
    for tile in tiles:
        ops.append(f"{_n(tile.window_u)} {_n(tile.window_v)} {_n(tile.window_width)} {_n(tile.window_height)} re S")
    ops.append("0.85 0 0 rg")
    for tile in tiles:
        label = f"{tile.row + 1},{tile.col + 1}"
        ops.append(_text(tile.window_u + 4.0 / scale, tile.window_v + 12.0 / scale, 9.0 / scale, label))
    ops.append("Q")
    return width, height, ops


def to_pdf(drawing: PadDrawing, sheet: str = "A4", overlap_mm: float = 10.0) -> bytes:
    """The drawing as a PDF document, one page per tile (``sheet``: A4, A3 or full).

    Tiled documents start with an assembly page (the pad reduced, the grid of sheets).
    """
    tiles = plan_tiles(drawing, sheet, overlap_mm)
    body = drawing_ops(drawing)
    objects: list[bytes] = []  # object n is objects[n-1]
    page_refs = []
    objects.append(b"<< /Type /Catalog /Pages 2 0 R >>")
    objects.append(b"")  # pages tree, filled once the page refs are known
    objects.append(b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica /Encoding /WinAnsiEncoding >>")
    pages: list[tuple[float, float, list[str]]] = []
    if sheet != "full":
        pages.append(_overview(drawing, tiles, overlap_mm))
    for tile in tiles:
        ops: list[str] = []
        if sheet == "full":
            ops += body
        else:
            ops += [f"q {_n(PRINTER_MARGIN_MM)} {_n(PRINTER_MARGIN_MM)} {_n(tile.window_width)} {_n(tile.window_height)} re W n",
                    f"q 1 0 0 1 {_n(PRINTER_MARGIN_MM - tile.window_u)} {_n(PRINTER_MARGIN_MM - tile.window_v)} cm"]
            ops += body
            ops += ["Q", "Q"] + _marks(tile, overlap_mm)
        pages.append((tile.sheet_width, tile.sheet_height, ops))
    for width, height, page_ops in pages:
        h_pt = height * PT_PER_MM
        ops = [f"q {_n(PT_PER_MM)} 0 0 {_n(-PT_PER_MM)} 0 {_n(h_pt)} cm", *page_ops, "Q"]
        stream = ("\n".join(ops) + "\n").encode("latin-1")
        objects.append(b"<< /Length %d >>\nstream\n" % len(stream) + stream + b"endstream")
        content_ref = len(objects)
        objects.append(
            (f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {_n(width * PT_PER_MM)} {_n(h_pt)}] "
             f"/Resources << /Font << /F1 3 0 R >> >> /Contents {content_ref} 0 R >>").encode("ascii"))
        page_refs.append(len(objects))
    kids = " ".join(f"{ref} 0 R" for ref in page_refs)
    objects[1] = f"<< /Type /Pages /Kids [{kids}] /Count {len(page_refs)} >>".encode("ascii")

    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for number, content in enumerate(objects, start=1):
        offsets.append(len(out))
        out += b"%d 0 obj\n" % number + content + b"\nendobj\n"
    xref = len(out)
    out += b"xref\n0 %d\n0000000000 65535 f \n" % (len(objects) + 1)
    out += b"".join(b"%010d 00000 n \n" % offset for offset in offsets)
    out += b"trailer\n<< /Size %d /Root 1 0 R >>\nstartxref\n%d\n%%%%EOF\n" % (len(objects) + 1, xref)
    return bytes(out)
