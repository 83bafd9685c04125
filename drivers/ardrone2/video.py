"""H.264 decoding of PaVE frames with PyAV, starting at the first IDR frame.

Decoding runs in the event loop: a 640×360 frame costs about 1 ms here
(``helideck bench driver`` prints the figure), i.e. ~3 % of one core at
30 fps. A thread or process hop would cost more than that in copies and
latency; vision, which is slow, runs in its own worker process instead.

P-frames are only decoded after a key frame: a stream may start with
P-frames, and after a lost reference picture the following P-frames would
come out smeared, so the decoder then waits for the next IDR or I frame.
Loss is judged from the H.264 slice headers' ``frame_num`` (see ``h264.py``),
not from PaVE frame numbers, which also jump when the encoder merely skipped
a camera frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import av
import numpy as np

from drivers.ardrone2.h264 import FrameNumTracker
from drivers.ardrone2.pave import FrameType, PaveFrame

KEY_FRAME_TYPES = (FrameType.IDR, FrameType.I)


@dataclass(frozen=True, slots=True)
class VideoFrame:
    """One decoded picture (BGR, rows × columns × 3) with the drone's frame number and clock."""

    image: np.ndarray
    frame_number: int
    timestamp_ms: int  # the drone's video clock
    received_at: float  # receiver's monotonic clock (s) when the last byte arrived
    frame_type: int

    @property
    def width(self) -> int:
        return int(self.image.shape[1])

    @property
    def height(self) -> int:
        return int(self.image.shape[0])


@dataclass(slots=True)
class DecoderStats:
    decoded: int = 0
    skipped_before_key: int = 0  # frames waiting for the first (or next) key frame
    errors: int = 0  # frames the codec rejected
    gaps: int = 0  # jumps in PaVE frame numbers (informational: skipped camera frames or lost ones)
    reference_losses: int = 0  # gaps in H.264 frame_num: a reference picture never arrived


class H264Decoder:
    """Feeds PaVE payloads to a PyAV H.264 decoder; returns decoded frames, never raises on bad data."""

    def __init__(self) -> None:
        self.stats = DecoderStats()
        self.reset()

    @staticmethod
    def _new_codec() -> av.CodecContext:
        codec = av.CodecContext.create("h264", "r")
        # One thread: frame threading would delay every picture by a frame or more.
        codec.thread_type = "NONE"
        codec.thread_count = 1
        return codec

    def reset(self) -> None:
        """Forget the stream (after a reconnect): wait for the next IDR again."""
        self._codec = self._new_codec()
        self._synced = False
        self._has_parameter_sets = False  # SPS/PPS come with IDR frames; after one, an I frame can resync
        self._last_number: int | None = None
        self._frame_nums = FrameNumTracker()

    def decode(self, frame: PaveFrame, received_at: float = 0.0) -> list[VideoFrame]:
        header = frame.header
        if self._last_number is not None and header.frame_number != self._last_number + 1:
            self.stats.gaps += 1
        self._last_number = header.frame_number
        if not self._frame_nums.check(frame.payload):
            self.stats.reference_losses += 1
            self._synced = self._synced and header.frame_type in KEY_FRAME_TYPES
        if not self._synced:
            if header.frame_type != FrameType.IDR and not (self._has_parameter_sets and header.frame_type == FrameType.I):
                self.stats.skipped_before_key += 1
                return []
            self._synced = True
        try:
            pictures = self._codec.decode(av.Packet(frame.payload))
        except (av.error.FFmpegError, ValueError):
            self.stats.errors += 1
            self._synced = False
            return []
        self._has_parameter_sets = True
        out = []
        for picture in pictures:
            out.append(VideoFrame(picture.to_ndarray(format="bgr24"), header.frame_number, header.timestamp_ms, received_at, header.frame_type))
        self.stats.decoded += len(out)
        return out
