"""``helideck pad --out FILE.svg|FILE.pdf|FILE.png``: print the helipad at true scale.

The drawing comes from the ``[pad]`` section the estimator reads, so the
print and the estimator cannot disagree. ``--diameter-mm`` scales the whole
pad uniformly; the estimator must then use the scaled geometry, which is
written next to the print as ``FILE.pad.toml`` (paste it over ``[pad]``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from daemon.errors import CommandError
from daemon.field.pdf import PdfLayoutError, plan_tiles, to_pdf
from daemon.field.png import encode_png
from daemon.field.svg import to_svg
from daemon.settings import load_settings
from estimation.geometry import PadGeometry
from estimation.pad_drawing import draw_pad, rasterise, scaled_geometry

FORMATS = (".svg", ".pdf", ".png")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("pad", help="draw the helipad at true scale as SVG, tiled PDF or PNG")
    parser.add_argument("--out", required=True, metavar="FILE", help="output file: .svg, .pdf or .png")
    parser.add_argument("--diameter-mm", type=float, default=None,
                        help="green disc diameter (default: the configured pad, 780 mm); scales the pad uniformly")
    parser.add_argument("--sheet", choices=("A4", "A3", "full"), default="A4",
                        help="PDF only: tile on A4 or A3 sheets, or one full-size page (default A4)")
    parser.add_argument("--overlap-mm", type=float, default=10.0, help="PDF only: overlap between tiles (default 10)")
    parser.add_argument("--px-per-mm", type=float, default=4.0, help="PNG only: resolution (default 4 px/mm ≈ 100 dpi)")
    parser.set_defaults(func=run)


def pad_toml(geometry: PadGeometry) -> str:
    """The ``[pad]`` dimensions as TOML, for a pad printed at another size."""
    def num(value: float) -> str:
        return f"{value:.6f}".rstrip("0").rstrip(".")

    lines = ["# Geometry of a pad printed by `helideck pad --diameter-mm`; replace the dimensions in [pad] with these.",
             "[pad]"]
    for name, value in geometry.model_dump(exclude={"colours"}).items():
        if isinstance(value, tuple | list):
            lines.append(f"{name} = [{', '.join(num(v) for v in value)}]")
        else:
            lines.append(f"{name} = {num(value)}")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise CommandError(f"--out {out}: unknown format {suffix or '(none)'!r}; use a .svg, .pdf or .png file name")
    if args.diameter_mm is not None and not 50.0 <= args.diameter_mm <= 5000.0:
        raise CommandError(f"--diameter-mm {args.diameter_mm}: must lie between 50 and 5000 mm")
    if not args.px_per_mm > 0 or args.px_per_mm > 40:
        raise CommandError(f"--px-per-mm {args.px_per_mm}: must lie in (0, 40]")
    geometry = load_settings(args.config).pad
    drawing = draw_pad(geometry, args.diameter_mm)
    try:
        if suffix == ".svg":
            data = to_svg(drawing).encode("utf-8")
        elif suffix == ".pdf":
            data = to_pdf(drawing, args.sheet, args.overlap_mm)
        else:
            data = encode_png(rasterise(drawing, args.px_per_mm), args.px_per_mm)
    except PdfLayoutError as error:
        raise CommandError(str(error)) from None
    try:
        out.write_bytes(data)
    except OSError as error:
        raise CommandError(f"cannot write {out}: {error.strerror or error}") from None
    diameter = 2000.0 * geometry.disc_radius if args.diameter_mm is None else args.diameter_mm
    detail = ""
    if suffix == ".pdf":
        tiles = plan_tiles(drawing, args.sheet, args.overlap_mm)
        detail = (", one page" if args.sheet == "full" else
                  f", {len(tiles)} sheet(s) of {args.sheet} ({tiles[0].rows} rows × {tiles[0].cols} columns) after an assembly page")
    print(f"wrote {out}: pad {diameter:.0f} mm at true scale{detail}")
    if args.diameter_mm is not None and abs(args.diameter_mm - 2000.0 * geometry.disc_radius) > 1e-6:
        side = out.with_suffix(".pad.toml")
        try:
            side.write_text(pad_toml(scaled_geometry(geometry, args.diameter_mm)), encoding="utf-8")
        except OSError as error:
            raise CommandError(f"cannot write {side}: {error.strerror or error}") from None
        print(f"the estimator needs the matching geometry: wrote {side} (use it as [pad] in the configuration)",
              file=sys.stderr)
    return 0
