"""H.264 decoding of PaVE frames with PyAV, starting at the first IDR frame.

Decoding runs off the event loop, on one worker thread
(:class:`ThreadedDecoder`): a 640×360 frame costs about 1 ms on an idle
machine but 10–75 ms on a loaded one, and the loop that carries an
emergency stop must never wait for it. PyAV releases the GIL while it
decodes and converts, and the hop costs tens of microseconds. One thread,
awaited frame by frame, keeps the decoder single-threaded and the pictures
in stream order; :func:`receive_pictures` is the receiving path the driver
(and ``helideck bench driver``, which prints the loop stalls both ways) uses.

P-frames are only decoded after a key frame: a stream may start with
P-frames, and after a lost reference picture the following P-frames would
come out smeared, so the decoder then waits for the next IDR or I frame.
Loss is judged from the H.264 slice headers' ``frame_num`` (see ``h264.py``),
not from PaVE frame numbers, which also jump when the encoder merely skipped
a camera frame.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Protocol

import av
import numpy as np

from drivers.ardrone2.h264 import FrameNumTracker
from drivers.ardrone2.pave import FrameType, PaveFrame, PaveFramer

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


class AsyncDecoder(Protocol):
    async def decode(self, frame: PaveFrame, received_at: float) -> list[VideoFrame]: ...


class ThreadedDecoder:
    """An :class:`H264Decoder` driven from the event loop but run on one worker thread of its own.

    Calls are awaited one at a time, so the decoder is never used from two
    threads at once and pictures come out in stream order. Cancelling a
    ``decode`` leaves the frame in hand to finish on the thread; :meth:`close`
    waits for it, so nothing decodes once the driver has closed.
    """

    def __init__(self, decoder: H264Decoder) -> None:
        self.decoder = decoder
        self._executor = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="ardrone2-h264")
        self._in_flight: concurrent.futures.Future | None = None

    async def _run(self, function: Callable, *args: object):  # noqa: ANN202 - the function's own result
        future = self._executor.submit(function, *args)
        self._in_flight = future
        return await asyncio.wrap_future(future)

    async def decode(self, frame: PaveFrame, received_at: float) -> list[VideoFrame]:
        return await self._run(self.decoder.decode, frame, received_at)

    async def reset(self) -> None:
        """Forget the stream (a reconnect), in turn behind any frame still on the thread."""
        await self._run(self.decoder.reset)

    async def close(self) -> None:
        """Stop the thread once the frame it may still hold is done. Idempotent."""
        self._executor.shutdown(wait=False, cancel_futures=True)
        future, self._in_flight = self._in_flight, None
        if future is not None and not future.done():
            with contextlib.suppress(Exception, asyncio.CancelledError):
                await asyncio.wrap_future(future)


async def receive_pictures(
    reader: asyncio.StreamReader,
    framer: PaveFramer,
    decoder: AsyncDecoder,
    on_chunk: Callable[[int], None] | None = None,
) -> AsyncIterator[VideoFrame]:
    """Pictures from a video connection in stream order, each stamped with its last chunk's arrival (loop clock).

    ``on_chunk(bytes)`` runs after each chunk's frames are out (the driver
    updates its counters there). Ends when the peer closes; OSError passes up.
    """
    loop = asyncio.get_running_loop()
    while chunk := await reader.read(65536):
        received_at = loop.time()
        for frame in framer.feed(chunk):
            for picture in await decoder.decode(frame, received_at):
                yield picture
        if on_chunk is not None:
            on_chunk(len(chunk))
