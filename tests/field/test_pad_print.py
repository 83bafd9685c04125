"""`helideck pad`: the SVG and PDF, parsed back, measure to SPEC §2 within 0.5 mm.

The expected dimensions are SPEC §2's table typed in here, not read from the
configuration, so a drift in either config.toml or the drawing code fails.
"""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from daemon.cli import main
from daemon.field.png import png_px_per_mm
from tests.field.pdfread import PT_PER_MM, read_pdf

TOL_MM = 0.5
SVG_NS = {"s": "http://www.w3.org/2000/svg"}

# SPEC §2 in millimetres, pad frame (x along the arrow, y left).
DISC_R = 390.0
RING_R, RING_W = 252.0, 18.0
ARROW = np.array([[300.0, 0.0], [252.0, 48.0], [252.0, -48.0]])
# The H: legs 40 wide along y × 280 long along x centred at y = ±80; bar 120 along y × 40 along x.
H_LEG_Y = ((60.0, 100.0), (-100.0, -60.0))
H_LEG_X = (-140.0, 140.0)
H_BAR = ((-20.0, 20.0), (-60.0, 60.0))  # x range, y range


def h_expected_vertices() -> np.ndarray:
    return np.array([
        [140, 100], [-140, 100], [-140, 60], [-20, 60], [-20, -60], [-140, -60],
        [-140, -100], [140, -100], [140, -60], [20, -60], [20, 60], [140, 60],
    ], dtype=float)


def assert_same_vertex_set(measured: np.ndarray, expected: np.ndarray, what: str) -> None:
    assert len(measured) == len(expected), f"{what}: {len(measured)} vertices, expected {len(expected)}"
    for point in expected:
        nearest = np.min(np.linalg.norm(measured - point, axis=1))
        assert nearest <= TOL_MM, f"{what}: no vertex within {TOL_MM} mm of {point} (nearest {nearest:.3f} mm)"


def h_occupancy_checks(h_polygon_mm: np.ndarray) -> None:
    """Point-in-polygon probes: the legs and bar are filled, the gaps between them are not."""
    import cv2

    contour = h_polygon_mm.astype(np.float32).reshape(-1, 1, 2)

    def inside(x, y):
        return cv2.pointPolygonTest(contour, (float(x), float(y)), False) > 0

    for (y0, y1) in H_LEG_Y:
        assert inside(0.0, (y0 + y1) / 2) and inside(130.0, (y0 + y1) / 2) and inside(-130.0, (y0 + y1) / 2)
    assert not inside(0.0, 100.6) and not inside(0.0, -100.6), "nothing beyond the legs' outer edges"
    assert inside(0.0, 0.0), "the cross-bar must cover the centre"
    assert not inside(60.0, 0.0) and not inside(-60.0, 0.0), "above and below the bar the H must be open"


@pytest.fixture(scope="module")
def svg_path(tmp_path_factory):
    out = tmp_path_factory.mktemp("pad") / "pad.svg"
    assert main(["pad", "--out", str(out)]) == 0
    return out


def svg_measure(path):
    root = ET.parse(path).getroot()
    assert root.get("width").endswith("mm") and root.get("height").endswith("mm")
    width_mm = float(root.get("width")[:-2])
    vb = [float(v) for v in root.get("viewBox").split()]
    unit_mm = width_mm / vb[2]  # mm per user unit
    by_id = {el.get("id"): el for el in root.iter() if el.get("id")}
    disc = by_id["disc"]
    cu, cv = float(disc.get("cx")), float(disc.get("cy"))

    def to_pad(u, v):  # page (u right, v down) → pad frame mm, centred on the disc as measured
        return np.stack([(cv - np.asarray(v)) * unit_mm, (cu - np.asarray(u)) * unit_mm], axis=-1)

    def polygon(el):
        pts = np.array([[float(c) for c in pair.split(",")] for pair in el.get("points").split()])
        return to_pad(pts[:, 0], pts[:, 1])

    ring = by_id["ring"]
    assert (float(ring.get("cx")), float(ring.get("cy"))) == (cu, cv), "ring must be concentric with the disc"
    return {
        "disc_r": float(disc.get("r")) * unit_mm,
        "ring_r": float(ring.get("r")) * unit_mm,
        "ring_w": float(ring.get("stroke-width")) * unit_mm,
        "arrow": polygon(by_id["arrow"]),
        "h": polygon(by_id["h"]),
        "fills": {k: by_id[k].get("fill") for k in ("disc", "arrow", "h")},
    }


def test_svg_measures_to_spec(svg_path):
    m = svg_measure(svg_path)
    assert abs(m["disc_r"] - DISC_R) <= TOL_MM
    assert abs(m["ring_r"] - RING_R) <= TOL_MM and abs(m["ring_w"] - RING_W) <= TOL_MM
    assert_same_vertex_set(m["arrow"], ARROW, "arrow")
    assert_same_vertex_set(m["h"], h_expected_vertices(), "H")
    h_occupancy_checks(m["h"])
    # The arrow's apex is the vertex farthest along +x: it must point up the page (the bow).
    assert m["arrow"][np.argmax(m["arrow"][:, 0])][0] == pytest.approx(300.0, abs=TOL_MM)
    assert m["fills"]["h"].lower() == "#ffffff"


def test_svg_carries_scale_bar_and_arrow_meaning(svg_path):
    text = svg_path.read_text()
    assert "bow" in text.lower() and "100 mm" in text


def test_scaled_pad_scales_every_dimension_and_writes_its_geometry(tmp_path):
    out = tmp_path / "small.svg"
    assert main(["pad", "--out", str(out), "--diameter-mm", "500"]) == 0
    k = 500.0 / 780.0
    m = svg_measure(out)
    assert abs(m["disc_r"] - DISC_R * k) <= TOL_MM
    assert abs(m["ring_r"] - RING_R * k) <= TOL_MM and abs(m["ring_w"] - RING_W * k) <= TOL_MM
    assert_same_vertex_set(m["arrow"], ARROW * k, "arrow")
    assert_same_vertex_set(m["h"], h_expected_vertices() * k, "H")
    side = out.with_suffix(".pad.toml")
    import tomllib

    from estimation.geometry import PadGeometry

    pad = tomllib.loads(side.read_text())["pad"]
    from daemon.settings import load_settings

    scaled = PadGeometry.model_validate({**pad, "colours": load_settings().pad.colours.model_dump()})
    assert scaled.disc_radius == pytest.approx(0.25, abs=1e-6)
    assert scaled.arrow_distance == pytest.approx(0.3 * k, abs=1e-6)


def fit_circle_centre(points: np.ndarray) -> np.ndarray:
    """Least-squares (Kåsa) circle centre: x² + y² = 2ax + 2by + c."""
    a = np.column_stack([2 * points, np.ones(len(points))])
    solution, *_ = np.linalg.lstsq(a, (points ** 2).sum(axis=1), rcond=None)
    return solution[:2]


def pdf_page_shapes(page):
    """Disc centre (device pt), then every shape converted to pad-frame mm."""
    fills = page.fills
    green = [f for f in fills if f.rgb[1] > 0.3 and f.rgb[0] < 0.1 and f.rgb[2] < 0.1]
    orange = [f for f in fills if f.rgb[0] > 0.9 and 0.4 < f.rgb[1] < 0.8 and f.rgb[2] < 0.1]
    white = [f for f in fills if min(f.rgb) > 0.95]
    assert len(green) == 1 and len(orange) == 2 and len(white) == 1, "expected one disc, ring + arrow, one H"
    disc_pts = green[0].subpaths[0]
    centre = fit_circle_centre(disc_pts)

    def to_pad(points):  # device pt, y up → pad mm: x_L = page up, y_L = page left
        d = (np.asarray(points) - centre) / PT_PER_MM
        return np.stack([d[:, 1], -d[:, 0]], axis=-1)

    ring = next(f for f in orange if f.even_odd)
    arrow = next(f for f in orange if not f.even_odd)
    return centre, {
        "disc": to_pad(disc_pts),
        "ring": [to_pad(s) for s in ring.subpaths],
        "arrow": to_pad(arrow.subpaths[0]),
        "h": to_pad(white[0].subpaths[0]),
    }, to_pad


def assert_pdf_shapes_to_spec(shapes):
    radii = np.linalg.norm(shapes["disc"], axis=1)
    assert np.all(np.abs(radii - DISC_R) <= TOL_MM), f"disc radius {radii.min():.2f}..{radii.max():.2f} mm"
    ring_radii = sorted(float(np.mean(np.linalg.norm(s, axis=1))) for s in shapes["ring"])
    for sub in shapes["ring"]:
        r = np.linalg.norm(sub, axis=1)
        assert r.max() - r.min() <= TOL_MM, "ring edges must be round"
    assert abs(ring_radii[0] - (RING_R - RING_W / 2)) <= TOL_MM
    assert abs(ring_radii[1] - (RING_R + RING_W / 2)) <= TOL_MM
    assert_same_vertex_set(shapes["arrow"], ARROW, "arrow")
    assert_same_vertex_set(shapes["h"], h_expected_vertices(), "H")
    h_occupancy_checks(shapes["h"])


def test_full_size_pdf_measures_to_spec(tmp_path):
    out = tmp_path / "pad.pdf"
    assert main(["pad", "--out", str(out), "--sheet", "full"]) == 0
    pages = read_pdf(out.read_bytes())
    assert len(pages) == 1
    _, shapes, _ = pdf_page_shapes(pages[0])
    assert_pdf_shapes_to_spec(shapes)


@pytest.mark.parametrize("sheet,size_mm", [("A4", (210.0, 297.0)), ("A3", (297.0, 420.0))])
def test_tiled_pdf_sheets_cover_the_pad_with_overlap(tmp_path, sheet, size_mm):
    out = tmp_path / f"pad-{sheet}.pdf"
    assert main(["pad", "--out", str(out), "--sheet", sheet]) == 0
    data = out.read_bytes()
    pages = read_pdf(data)
    assert len(pages) > 2
    assert b"how to assemble" in data and not pages[0].clips, "the first page is the assembly overview"
    windows = []
    for page in pages[1:]:
        box_mm = sorted(np.array(page.media_box[2:]) / PT_PER_MM)
        assert box_mm == pytest.approx(sorted(size_mm), abs=0.01), "sheet must be exactly the paper size"
        _, shapes, to_pad = pdf_page_shapes(page)
        assert_pdf_shapes_to_spec(shapes)  # true scale on every sheet
        clip = page.clips[0]
        # The printable window keeps a margin a home printer can honour.
        lo, hi = clip.min(axis=0) / PT_PER_MM, clip.max(axis=0) / PT_PER_MM
        assert np.all(lo >= 9.99) and np.all(hi <= np.array(page.media_box[2:]) / PT_PER_MM - 9.99)
        corners = to_pad(clip)
        windows.append((corners.min(axis=0), corners.max(axis=0)))
    # Every point of the disc's bounding square is printed on some sheet.
    grid = np.linspace(-DISC_R, DISC_R, 60)
    for x, y in itertools.product(grid, grid):
        assert any(lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] for lo, hi in windows), f"({x:.0f}, {y:.0f}) mm not printed"
    # Neighbouring sheets share a 10 mm strip to tape them together.
    overlaps = []
    for (lo1, hi1), (lo2, hi2) in itertools.combinations(windows, 2):
        ox = min(hi1[0], hi2[0]) - max(lo1[0], lo2[0])
        oy = min(hi1[1], hi2[1]) - max(lo1[1], lo2[1])
        if ox > 0 and oy > 0:
            overlaps.append(min(ox, oy))
    assert overlaps and min(o for o in overlaps if o > 1.0) == pytest.approx(10.0, abs=0.01)


def test_png_records_its_print_resolution(tmp_path):
    import cv2

    out = tmp_path / "pad.png"
    assert main(["pad", "--out", str(out), "--px-per-mm", "2"]) == 0
    assert png_px_per_mm(out.read_bytes()) == pytest.approx(2.0)
    image = cv2.imread(str(out))
    assert image is not None and image.shape[1] == pytest.approx((780 + 30) * 2, abs=1)


@pytest.mark.parametrize("argv,fragment", [
    (["--out", "pad.jpg"], "use a .svg, .pdf or .png"),
    (["--out", "pad.svg", "--diameter-mm", "-3"], "--diameter-mm"),
    (["--out", "pad.pdf", "--overlap-mm", "500"], "overlap"),
    (["--out", "/nonexistent-dir/pad.svg"], "cannot write"),
])
def test_bad_arguments_get_one_clear_line(tmp_path, monkeypatch, capsys, argv, fragment):
    monkeypatch.chdir(tmp_path)
    assert main(["pad", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("helideck: error:") and fragment in err and "Traceback" not in err


def test_png_measures_to_spec(tmp_path):
    """Integrated coverage along lines through the PNG gives edge positions to a fraction of a pixel."""
    import cv2

    from daemon.settings import load_settings
    from estimation.pad_drawing import draw_pad

    ppm = 2.0
    out = tmp_path / "pad.png"
    assert main(["pad", "--out", str(out), "--px-per-mm", str(ppm)]) == 0
    image = cv2.imread(str(out)).astype(float) / 255.0
    layout = draw_pad(load_settings().pad)
    cu, cv = layout.centre[0] * ppm, layout.centre[1] * ppm  # pixel-edge coordinates of the pad centre

    def row(v_mm):  # image row through page v (mm)
        return image[int(cv + v_mm * ppm)]

    def col(u_mm):
        return image[:, int(cu + u_mm * ppm)]

    # Disc: the red channel is 1 on paper and 0 on green; between 350 and 393 mm from the centre the
    # paper's share of a line, in pixels, says where the edge is: radius = 393 mm - paper length.
    c, r = int(round(cu)), int(round(cv))
    spans = {
        "right": image[r, c + int(350 * ppm):c + int(393 * ppm), 2],
        "left": image[r, c - int(393 * ppm):c - int(350 * ppm), 2],
        "down": image[r + int(350 * ppm):r + int(393 * ppm), c, 2],
        "up": image[r - int(393 * ppm):r - int(350 * ppm), c, 2],
    }
    for direction, span in spans.items():
        radius = 393.0 - span.sum() / ppm
        assert abs(radius - DISC_R) <= 0.1, f"disc radius {radius:.3f} mm towards the {direction}"
    # Ring: on the green channel green is 102/255 and orange 149/255, so the orange share of a line
    # crossing the ring (230 to 275 mm from the centre) is its width.
    green_level, orange_level = 102 / 255, 149 / 255
    crossing = image[r, c + int(230 * ppm):c + int(275 * ppm), 1]
    ring_width = ((crossing - green_level) / (orange_level - green_level)).sum() / ppm
    assert abs(ring_width - RING_W) <= 0.1, f"ring width {ring_width:.3f} mm"
    # H: blue channel is 1 on white, 0 on green/orange. Along y through the centre the H spans ±100 mm;
    # along x through a leg (y = 80 mm, page left) it spans ±140 mm.
    across = row(0.0)[int(cu - 200 * ppm):int(cu + 200 * ppm), 0].sum() / ppm
    along = col(-80.0)[int(cv - 200 * ppm):int(cv + 200 * ppm), 0].sum() / ppm
    assert abs(across - 200.0) <= TOL_MM and abs(along - 280.0) <= TOL_MM, (across, along)


def test_pdf_cross_reference_table_points_at_every_object(tmp_path):
    """Strict readers locate objects through the xref table: every offset must land on its object."""
    import re

    out = tmp_path / "pad.pdf"
    assert main(["pad", "--out", str(out), "--sheet", "A3"]) == 0
    data = out.read_bytes()
    assert data.rstrip().endswith(b"%%EOF")
    start = int(re.search(rb"startxref\n(\d+)\n%%EOF", data).group(1))
    assert data[start:start + 4] == b"xref"
    header = re.match(rb"xref\n0 (\d+)\n", data[start:])
    count = int(header.group(1))
    entries = data[start + header.end():].split(b"\n")[:count]
    for number, entry in enumerate(entries[1:], start=1):
        offset = int(entry[:10])
        assert data[offset:].startswith(b"%d 0 obj" % number), f"object {number}"
    lengths = re.findall(rb"<< /Length (\d+) >>\nstream\n", data)
    for match in re.finditer(rb"<< /Length (\d+) >>\nstream\n", data):
        length = int(match.group(1))
        assert data[match.end() + length:match.end() + length + 9] == b"endstream"
    assert lengths
