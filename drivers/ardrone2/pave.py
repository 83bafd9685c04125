"""PaVE framing of the AR.Drone 2.0 video stream (TCP 5555), both ways.

Every H.264 access unit arrives behind a "Parrot Video Encapsulation" header
(64 bytes, 68 on some firmware). TCP delivers the stream in arbitrary pieces,
so :class:`PaveFramer` buffers what it is fed and returns only complete
frames; after garbage (or a corrupt header) it searches for the next "PaVE"
signature instead of giving up. The simulator writes frames with
:meth:`PaveHeader.pack`.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, field, replace
from typing import Final

from drivers.ardrone2.errors import PaveError

SIGNATURE: Final = b"PaVE"
BASE_HEADER_SIZE: Final = 64
HEADER_SIZES: Final = (64, 68)
MAX_HEADER_SIZE: Final = 255  # header_size is a u16, but no firmware sends more than 68
MAX_PAYLOAD: Final = 2 * 1024 * 1024  # a 720p I-frame is ~100 kB; larger sizes mean a corrupt header
CODEC_H264: Final = 4

_HEADER = struct.Struct("<4sBBHIHHHHIIBBBBIIHBBBB2sI12s")
assert _HEADER.size == BASE_HEADER_SIZE


class FrameType(enum.IntEnum):
    UNKNOWN = 0
    IDR = 1
    I = 2  # noqa: E741 - the SDK's name
    P = 3
    HEADERS = 4


@dataclass(frozen=True, slots=True)
class PaveHeader:
    """One PaVE header, field for field (SPEC §4); ``extra`` holds bytes 64..header_size verbatim."""

    payload_size: int
    frame_number: int
    timestamp_ms: int
    frame_type: int
    encoded_width: int = 640
    encoded_height: int = 368
    display_width: int = 640
    display_height: int = 360
    version: int = 2
    video_codec: int = CODEC_H264
    header_size: int = BASE_HEADER_SIZE
    total_chunks: int = 1
    chunk_index: int = 0
    control: int = 0
    stream_byte_position_lw: int = 0
    stream_byte_position_uw: int = 0
    stream_id: int = 0
    total_slices: int = 1
    slice_index: int = 0
    header1_size: int = 0
    header2_size: int = 0
    reserved2: bytes = b"\x00\x00"
    advertised_size: int = 0
    reserved3: bytes = b"\x00" * 12
    extra: bytes = field(default=b"")

    def pack(self) -> bytes:
        if self.header_size != BASE_HEADER_SIZE + len(self.extra):
            raise PaveError(f"header_size {self.header_size} does not match 64 + {len(self.extra)} extra bytes")
        try:
            return _HEADER.pack(
                SIGNATURE, self.version, self.video_codec, self.header_size, self.payload_size,
                self.encoded_width, self.encoded_height, self.display_width, self.display_height,
                self.frame_number, self.timestamp_ms, self.total_chunks, self.chunk_index, self.frame_type,
                self.control, self.stream_byte_position_lw, self.stream_byte_position_uw, self.stream_id,
                self.total_slices, self.slice_index, self.header1_size, self.header2_size, self.reserved2,
                self.advertised_size, self.reserved3,
            ) + self.extra
        except struct.error as error:
            raise PaveError(f"PaVE header field out of range: {error}") from None

    @classmethod
    def unpack(cls, data: bytes | bytearray | memoryview) -> PaveHeader:
        """Parse a header from the start of ``data`` (which must hold at least ``header_size`` bytes)."""
        if len(data) < BASE_HEADER_SIZE:
            raise PaveError(f"PaVE header needs {BASE_HEADER_SIZE} bytes, got {len(data)}")
        values = _HEADER.unpack_from(data, 0)
        if values[0] != SIGNATURE:
            raise PaveError(f"bad PaVE signature {bytes(values[0])!r}")
        header_size, payload_size = values[3], values[4]
        if not BASE_HEADER_SIZE <= header_size <= MAX_HEADER_SIZE:
            raise PaveError(f"impossible PaVE header_size {header_size}")
        if payload_size > MAX_PAYLOAD:
            raise PaveError(f"PaVE payload_size {payload_size} exceeds {MAX_PAYLOAD}")
        if values[11] == 0 or values[12] >= values[11]:
            raise PaveError(f"PaVE chunk {values[12]} of {values[11]} is impossible")
        if len(data) < header_size:
            raise PaveError(f"PaVE header of {header_size} bytes truncated to {len(data)}")
        return cls(
            version=values[1], video_codec=values[2], header_size=header_size, payload_size=payload_size,
            encoded_width=values[5], encoded_height=values[6], display_width=values[7], display_height=values[8],
            frame_number=values[9], timestamp_ms=values[10], total_chunks=values[11], chunk_index=values[12],
            frame_type=values[13], control=values[14], stream_byte_position_lw=values[15],
            stream_byte_position_uw=values[16], stream_id=values[17], total_slices=values[18],
            slice_index=values[19], header1_size=values[20], header2_size=values[21], reserved2=values[22],
            advertised_size=values[23], reserved3=values[24], extra=bytes(data[BASE_HEADER_SIZE:header_size]),
        )


@dataclass(frozen=True, slots=True)
class PaveFrame:
    """A complete frame: its header and the H.264 bytes (all chunks joined)."""

    header: PaveHeader
    payload: bytes

    def pack(self) -> bytes:
        return replace(self.header, payload_size=len(self.payload)).pack() + self.payload


@dataclass(slots=True)
class FramerStats:
    frames: int = 0
    garbage_bytes: int = 0  # skipped while searching for a signature
    bad_headers: int = 0
    incomplete_chunks: int = 0  # chunked frames abandoned because a chunk went missing


class PaveFramer:
    """Incremental PaVE de-framer: :meth:`feed` bytes as they arrive, get back complete frames."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._chunks: list[bytes] = []
        self._chunk_header: PaveHeader | None = None
        self._wanted = 0  # buffer length needed before parsing is worth retrying
        self.stats = FramerStats()

    def reset(self) -> None:
        """Drop buffered bytes and partial chunks (after a reconnect); the counters keep counting."""
        self._buffer.clear()
        self._wanted = 0
        self._chunks, self._chunk_header = [], None

    @property
    def buffered(self) -> int:
        return len(self._buffer)

    def feed(self, data: bytes | bytearray | memoryview) -> list[PaveFrame]:
        self._buffer += data
        frames: list[PaveFrame] = []
        if len(self._buffer) < self._wanted:
            return frames  # still inside the frame whose header was already read: nothing to re-parse
        self._wanted = 0
        while True:
            start = self._buffer.find(SIGNATURE)
            if start < 0:
                # keep the last 3 bytes: they may be the start of a signature split across reads
                keep = min(len(self._buffer), len(SIGNATURE) - 1)
                self.stats.garbage_bytes += len(self._buffer) - keep
                del self._buffer[: len(self._buffer) - keep]
                return frames
            if start:
                self.stats.garbage_bytes += start
                del self._buffer[:start]
            if len(self._buffer) < BASE_HEADER_SIZE:
                self._wanted = BASE_HEADER_SIZE
                return frames
            header_size = int.from_bytes(self._buffer[6:8], "little")
            needed = min(max(header_size, BASE_HEADER_SIZE), MAX_HEADER_SIZE + 1)  # an absurd size is rejected below
            if len(self._buffer) < needed:
                self._wanted = needed
                return frames
            try:
                header = PaveHeader.unpack(bytes(self._buffer[: max(header_size, BASE_HEADER_SIZE)]))
            except PaveError:
                self.stats.bad_headers += 1
                del self._buffer[: len(SIGNATURE)]  # resync: look for the next signature
                continue
            end = header.header_size + header.payload_size
            if len(self._buffer) < end:
                self._wanted = end
                return frames
            payload = bytes(self._buffer[header.header_size:end])
            del self._buffer[:end]
            frame = self._assemble(header, payload)
            if frame is not None:
                self.stats.frames += 1
                frames.append(frame)

    def _assemble(self, header: PaveHeader, payload: bytes) -> PaveFrame | None:
        """Join chunks of one frame (total_chunks > 1); a frame with a missing chunk is dropped."""
        if header.total_chunks == 1:
            if self._chunks:
                self.stats.incomplete_chunks += 1
                self._chunks, self._chunk_header = [], None
            return PaveFrame(header, payload)
        expected = len(self._chunks)
        first = self._chunk_header
        if header.chunk_index != expected or (
            first is not None and (first.frame_number != header.frame_number or first.total_chunks != header.total_chunks)
        ):
            if self._chunks:
                self.stats.incomplete_chunks += 1
            self._chunks, self._chunk_header = [], None
            if header.chunk_index != 0:
                return None
        if not self._chunks:
            self._chunk_header = header
        self._chunks.append(payload)
        if len(self._chunks) < header.total_chunks:
            return None
        joined = b"".join(self._chunks)
        assert self._chunk_header is not None
        complete = replace(self._chunk_header, payload_size=len(joined), total_chunks=1, chunk_index=0)
        self._chunks, self._chunk_header = [], None
        return PaveFrame(complete, joined)
