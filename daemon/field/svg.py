"""Serialise a :class:`PadDrawing` as SVG, written by hand (it is simple XML).

One user unit is one millimetre (``width="…mm"`` with a matching viewBox), so
any viewer or printer that honours the document size prints at true scale.
"""

from __future__ import annotations

from xml.sax.saxutils import escape, quoteattr

from estimation.pad_drawing import Annulus, Disc, PadDrawing, Polygon


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def _num(value: float) -> str:
    return f"{value:.4f}".rstrip("0").rstrip(".")


def to_svg(drawing: PadDrawing) -> str:
    w, h = _num(drawing.width), _num(drawing.height)
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w}mm" height="{h}mm" viewBox="0 0 {w} {h}">',
        "<title>helideck landing pad</title>",
        f'<rect id="paper" x="0" y="0" width="{w}" height="{h}" fill="#ffffff"/>',
    ]
    for shape in drawing.shapes:
        if isinstance(shape, Disc):
            cu, cv = shape.centre
            out.append(f'<circle id="{shape.name}" cx="{_num(cu)}" cy="{_num(cv)}" r="{_num(shape.radius)}" fill="{_hex(shape.rgb)}"/>')
        elif isinstance(shape, Annulus):
            # A stroked circle is exactly an annulus: the stroke straddles the centre line.
            cu, cv = shape.centre
            r = (shape.inner_radius + shape.outer_radius) / 2.0
            width = shape.outer_radius - shape.inner_radius
            out.append(f'<circle id="{shape.name}" cx="{_num(cu)}" cy="{_num(cv)}" r="{_num(r)}" fill="none" '
                       f'stroke="{_hex(shape.rgb)}" stroke-width="{_num(width)}"/>')
        elif isinstance(shape, Polygon):
            points = " ".join(f"{_num(u)},{_num(v)}" for u, v in shape.points)
            out.append(f'<polygon id="{shape.name}" points="{points}" fill="{_hex(shape.rgb)}"/>')
    for line in drawing.lines:
        (u0, v0), (u1, v1) = line.start, line.end
        out.append(f'<line x1="{_num(u0)}" y1="{_num(v0)}" x2="{_num(u1)}" y2="{_num(v1)}" '
                   f'stroke="{_hex(line.rgb)}" stroke-width="{_num(line.width)}" stroke-linecap="round"/>')
    for text in drawing.texts:
        u, v = text.position
        out.append(f'<text x="{_num(u)}" y="{_num(v)}" font-family="Helvetica, Arial, sans-serif" '
                   f'font-size="{_num(text.size)}" text-anchor={quoteattr(text.anchor)} fill="{_hex(text.rgb)}">'
                   f"{escape(text.text)}</text>")
    out.append("</svg>")
    return "\n".join(out) + "\n"
