"""H.264 encoding of simulator frames into PaVE-framed access units, as the drone streams them.

libx264 through PyAV, tuned like the drone's live stream: zero latency (no
B-frames, no look-ahead, one access unit out per frame in), an IDR every
``idr_interval_s`` with SPS/PPS repeated before it (so a client joining
mid-stream can start there), no scene-cut keyframes (the rhythm stays
fixed) and one thread (x264's output then depends only on its input, which
the deterministic ``--fast`` mode needs). The PaVE header comes from
:mod:`drivers.ardrone2.pave`: encoded 640×368 (whole macroblocks), display
640×360, 64-byte header, as the real drone's.
"""

from __future__ import annotations

from fractions import Fraction

import av
import cv2
import numpy as np

from drivers.ardrone2.pave import FrameType, PaveFrame, PaveHeader


class PaveEncoder:
    """BGR frames in, packed PaVE frames (header + H.264 access unit) out."""

    def __init__(self, width: int, height: int, fps: float, idr_every: int, crf: int = 23, preset: str = "ultrafast") -> None:
        self.width, self.height = width, height
        self.context = av.CodecContext.create("libx264", "w")
        self.context.width = width
        self.context.height = height
        self.context.pix_fmt = "yuv420p"
        self.context.time_base = Fraction(1, max(1, round(fps)))
        self.context.framerate = Fraction(max(1, round(fps)), 1)
        self.context.options = {
            "preset": preset,
            "tune": "zerolatency",
            "crf": str(crf),
            "threads": "1",
            "x264-params": f"keyint={idr_every}:min-keyint={idr_every}:scenecut=0:repeat-headers=1",
        }
        self.context.open()
        self._pts = 0
        self.stream_position = 0
        # One picture, refilled per frame: x264 copies its input before encode() returns (no look-ahead, one
        # thread), so the same buffers serve every frame and a 30 fps stream allocates nothing per picture.
        self._yuv = np.empty((height * 3 // 2, width), np.uint8)
        self._picture = av.VideoFrame(width, height, "yuv420p")
        self._planes = [np.frombuffer(plane, np.uint8).reshape(plane.height, plane.line_size)[:, : plane.width] for plane in self._picture.planes]
        quarter = height // 4  # OpenCV's I420: the Y rows, then U and V each as height/4 rows of full width
        self._chroma = [self._yuv[height + i * quarter : height + (i + 1) * quarter].reshape(height // 2, width // 2) for i in (0, 1)]

    def encode(self, image_bgr: np.ndarray, frame_number: int, timestamp_ms: int) -> list[bytes]:
        """Encode one frame; returns the PaVE frames it produced (one with these settings)."""
        if image_bgr.shape[:2] != (self.height, self.width):
            image_bgr = cv2.resize(image_bgr, (self.width, self.height), interpolation=cv2.INTER_AREA)
        cv2.cvtColor(image_bgr, cv2.COLOR_BGR2YUV_I420, dst=self._yuv)
        self._planes[0][:] = self._yuv[: self.height]
        self._planes[1][:], self._planes[2][:] = self._chroma
        frame = self._picture
        frame.pts = self._pts
        self._pts += 1
        out = []
        for packet in self.context.encode(frame):
            payload = bytes(packet)
            header = PaveHeader(
                payload_size=len(payload),
                frame_number=frame_number,
                timestamp_ms=timestamp_ms & 0xFFFFFFFF,
                frame_type=int(FrameType.IDR if packet.is_keyframe else FrameType.P),
                encoded_width=(self.width + 15) // 16 * 16,
                encoded_height=(self.height + 15) // 16 * 16,
                display_width=self.width,
                display_height=self.height,
                stream_byte_position_lw=self.stream_position & 0xFFFFFFFF,
                stream_byte_position_uw=(self.stream_position >> 32) & 0xFFFFFFFF,
                advertised_size=len(payload),
            )
            self.stream_position += len(payload)
            out.append(PaveFrame(header, payload).pack())
        return out

    def close(self) -> None:
        try:
            self.context.close()
        except (AttributeError, av.error.FFmpegError):  # older PyAV has no close(); the GC frees it
            pass
