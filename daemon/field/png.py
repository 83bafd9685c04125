"""Encode a rasterised pad as PNG with its print resolution recorded (a ``pHYs`` chunk).

Without ``pHYs`` a printer guesses 72 or 96 dpi and the pad comes out the
wrong size; with it, "print at 100 %" gives true scale.
"""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np


def encode_png(image_bgr: np.ndarray, px_per_mm: float) -> bytes:
    ok, encoded = cv2.imencode(".png", image_bgr)
    if not ok:
        raise ValueError("OpenCV could not encode the image as PNG")
    data = encoded.tobytes()
    per_metre = round(px_per_mm * 1000.0)
    payload = struct.pack(">IIB", per_metre, per_metre, 1)  # unit 1 = metre
    chunk = struct.pack(">I", len(payload)) + b"pHYs" + payload + struct.pack(">I", zlib.crc32(b"pHYs" + payload))
    ihdr_end = 8 + 8 + 13 + 4  # signature, IHDR length+type, IHDR data, CRC
    return data[:ihdr_end] + chunk + data[ihdr_end:]


def png_px_per_mm(data: bytes) -> float | None:
    """The resolution a PNG's ``pHYs`` chunk records, in px/mm (None when absent or not metric)."""
    position = 8
    while position + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[position:position + 8])
        if kind == b"pHYs":
            x, _, unit = struct.unpack(">IIB", data[position + 8:position + 17])
            return x / 1000.0 if unit == 1 else None
        if kind == b"IDAT":
            return None
        position += 12 + length
    return None
