"""Just enough H.264 bitstream parsing to tell whether a reference picture went missing.

PaVE frame numbers are not a reliable loss signal: an encoder that skips a
camera frame (the drone under load, the simulator when rendering lags)
leaves a hole in the numbering while the H.264 stream stays intact. The
slice header's ``frame_num`` is: it grows by one per reference picture, so
a jump means a picture the following P-frames refer to never arrived
(H.264 §7.4.3, "gaps in frame_num"). :class:`FrameNumTracker` reads the SPS
for ``log2_max_frame_num`` and each picture's first slice header.
"""

from __future__ import annotations

from dataclasses import dataclass

NAL_SLICE = 1
NAL_IDR = 5
NAL_SPS = 7
_HIGH_PROFILES = {100, 110, 122, 244, 44, 83, 86, 118, 128, 138, 139, 134, 135}


class BitstreamError(ValueError):
    """The bytes do not parse as the expected H.264 syntax (the caller then skips the check)."""


def nal_units(data: bytes) -> list[bytes]:
    """Split Annex B bytes on 00 00 01 / 00 00 00 01 start codes (start codes removed)."""
    units: list[bytes] = []
    start = -1
    index = data.find(b"\x00\x00\x01")
    while index >= 0:
        if start >= 0:
            end = index - 1 if index > 0 and data[index - 1] == 0 else index
            units.append(data[start:end])
        start = index + 3
        index = data.find(b"\x00\x00\x01", start)
    if start >= 0:
        units.append(data[start:])
    return [unit for unit in units if unit]


def _rbsp(unit: bytes, limit: int = 64) -> bytes:
    """The first ``limit`` payload bytes with emulation-prevention bytes (00 00 03) removed."""
    out = bytearray()
    zeros = 0
    for byte in unit[1:limit + 1]:
        if zeros >= 2 and byte == 3:
            zeros = 0
            continue
        out.append(byte)
        zeros = zeros + 1 if byte == 0 else 0
    return bytes(out)


class _Bits:
    def __init__(self, data: bytes) -> None:
        self.data = data
        self.position = 0

    def bit(self) -> int:
        if self.position >= len(self.data) * 8:
            raise BitstreamError("bitstream ended early")
        value = (self.data[self.position >> 3] >> (7 - (self.position & 7))) & 1
        self.position += 1
        return value

    def bits(self, count: int) -> int:
        value = 0
        for _ in range(count):
            value = (value << 1) | self.bit()
        return value

    def ue(self) -> int:
        zeros = 0
        while self.bit() == 0:
            zeros += 1
            if zeros > 31:
                raise BitstreamError("Exp-Golomb code too long")
        return (1 << zeros) - 1 + self.bits(zeros)

    def se(self) -> int:
        value = self.ue()
        return (value + 1) // 2 if value & 1 else -(value // 2)


@dataclass(frozen=True, slots=True)
class SpsInfo:
    log2_max_frame_num: int
    separate_colour_plane: bool


def parse_sps(unit: bytes) -> SpsInfo:
    bits = _Bits(_rbsp(unit, 256))
    profile = bits.bits(8)
    bits.bits(16)  # constraint flags, level
    bits.ue()  # seq_parameter_set_id
    separate = False
    if profile in _HIGH_PROFILES:
        chroma_format = bits.ue()
        if chroma_format == 3:
            separate = bool(bits.bit())
        bits.ue()
        bits.ue()  # bit depths
        bits.bit()  # qpprime_y_zero_transform_bypass
        if bits.bit():  # seq_scaling_matrix_present
            for index in range(8 if chroma_format != 3 else 12):
                if bits.bit():
                    size = 16 if index < 6 else 64
                    last = next_scale = 8
                    for _ in range(size):
                        if next_scale:
                            next_scale = (last + bits.se() + 256) % 256
                        last = next_scale or last
    log2_max_frame_num = bits.ue() + 4
    if not 4 <= log2_max_frame_num <= 16:
        raise BitstreamError(f"log2_max_frame_num {log2_max_frame_num} out of range")
    return SpsInfo(log2_max_frame_num, separate)


@dataclass(frozen=True, slots=True)
class SliceInfo:
    idr: bool
    reference: bool  # nal_ref_idc != 0
    first_mb: int
    frame_num: int


def parse_slice(unit: bytes, sps: SpsInfo) -> SliceInfo:
    bits = _Bits(_rbsp(unit, 32))
    first_mb = bits.ue()
    bits.ue()  # slice_type
    bits.ue()  # pic_parameter_set_id
    if sps.separate_colour_plane:
        bits.bits(2)
    frame_num = bits.bits(sps.log2_max_frame_num)
    return SliceInfo(unit[0] & 0x1F == NAL_IDR, bool(unit[0] & 0x60), first_mb, frame_num)


class FrameNumTracker:
    """Feed each access unit; :meth:`check` says whether a reference picture is missing before it."""

    def __init__(self) -> None:
        self._sps: SpsInfo | None = None
        self._previous_reference: int | None = None

    def reset(self) -> None:
        self._previous_reference = None

    def check(self, access_unit: bytes) -> bool:
        """True when the stream is continuous (or cannot be judged); False on a gap in frame_num."""
        continuous = True
        for unit in nal_units(access_unit):
            kind = unit[0] & 0x1F
            try:
                if kind == NAL_SPS:
                    self._sps = parse_sps(unit)
                elif kind in (NAL_SLICE, NAL_IDR) and self._sps is not None:
                    info = parse_slice(unit, self._sps)
                    if info.first_mb != 0:
                        continue  # later slices of the same picture
                    modulo = 1 << self._sps.log2_max_frame_num
                    previous = self._previous_reference
                    if not info.idr and previous is not None and info.frame_num not in (previous, (previous + 1) % modulo):
                        continuous = False
                    if info.reference:
                        self._previous_reference = info.frame_num
            except BitstreamError:
                continue
        return continuous
