"""A tiny reader for the uncompressed vector PDFs `helideck pad` writes: enough to measure them.

It follows the graphics state (q/Q/cm), collects filled paths with their
colour and fill rule, and clip rectangles, all in device points. Bézier
segments are sampled so circles can be measured for roundness, not just at
their anchors.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

PT_PER_MM = 72.0 / 25.4


@dataclass
class FilledPath:
    rgb: tuple[float, float, float]
    even_odd: bool
    subpaths: list[np.ndarray]  # each (N, 2) in device points


@dataclass
class Page:
    media_box: tuple[float, float, float, float]
    fills: list[FilledPath]
    clips: list[np.ndarray]  # (4, 2) corners in device points


def _objects(data: bytes) -> dict[int, bytes]:
    return {int(m.group(1)): m.group(2) for m in re.finditer(rb"(\d+) 0 obj\n(.*?)\nendobj", data, re.S)}


def _tokens(stream: str):
    for m in re.finditer(r"\((?:\\.|[^\\)])*\)|/[^\s/\[\]()]+|[-+]?\d*\.?\d+(?:[eE][-+]?\d+)?|[A-Za-z*'\"]+|\S", stream):
        yield m.group(0)


def _bezier(p0, p1, p2, p3, n=8):
    t = np.linspace(0, 1, n + 1)[1:, None]
    return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t ** 2 * p2 + t ** 3 * p3


def read_pdf(data: bytes) -> list[Page]:
    assert data.startswith(b"%PDF-1."), "not a PDF"
    objects = _objects(data)
    pages = []
    for number, body in sorted(objects.items()):
        if b"/Type /Page /" not in body:  # a page, not the /Pages tree
            continue
        box = tuple(float(v) for v in re.search(rb"/MediaBox \[([^\]]+)\]", body).group(1).split())
        content = int(re.search(rb"/Contents (\d+) 0 R", body).group(1))
        raw = objects[content]
        stream = raw[raw.index(b"stream\n") + 7: raw.rindex(b"endstream")].decode("latin-1")
        pages.append(_run(stream, box))
    return pages


def _run(stream: str, box) -> Page:
    ctm = np.eye(3)
    stack = []
    operands: list[float] = []
    path: list[list[np.ndarray]] = []
    current = None
    fill_rgb = (0.0, 0.0, 0.0)
    fills: list[FilledPath] = []
    clips: list[np.ndarray] = []
    in_text = False
    pending_clip = False

    def dev(x, y):
        v = ctm.T @ np.array([x, y, 1.0])  # PDF row-vector convention: [x y 1] · M
        return v[:2]

    for token in _tokens(stream):
        if token == "BT":
            in_text = True
            continue
        if token == "ET":
            in_text = False
            operands.clear()
            continue
        if in_text:
            continue
        try:
            operands.append(float(token))
            continue
        except ValueError:
            pass
        op, args = token, operands
        operands = []
        if op == "q":
            stack.append(ctm.copy())
        elif op == "Q":
            ctm = stack.pop()
        elif op == "cm":
            a, b, c, d, e, f = args
            ctm = np.array([[a, b, 0], [c, d, 0], [e, f, 1]]) @ ctm
        elif op == "rg":
            fill_rgb = tuple(args)
        elif op == "m":
            current = [dev(*args)]
            path.append(current)
        elif op == "l":
            current.append(dev(*args))
        elif op == "c":
            p0 = current[-1]
            p1, p2, p3 = dev(*args[0:2]), dev(*args[2:4]), dev(*args[4:6])
            current.extend(_bezier(p0, p1, p2, p3))
        elif op == "re":
            x, y, w, h = args
            current = [dev(x, y), dev(x + w, y), dev(x + w, y + h), dev(x, y + h)]
            path.append(current)
        elif op == "W":
            pending_clip = True
        elif op in ("f", "f*"):
            fills.append(FilledPath(fill_rgb, op == "f*", [np.array(p) for p in path]))
            path = []
        elif op in ("S", "n"):
            if pending_clip and op == "n":
                clips.append(np.array(path[-1]))
                pending_clip = False
            path = []
    return Page(box, fills, clips)
