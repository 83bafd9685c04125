"""Where field tools get pictures from: image files, a recording, or the drone's live stream.

A recording is either raw PaVE bytes as the drone sends them on TCP 5555
(decoded with the driver's own framer and H.264 decoder, the one place that
knows the format) or any container PyAV opens (MP4, MKV, AVI...). The live
stream comes from the driver's ``Drone.video()``.
"""

from __future__ import annotations

import asyncio
import math
import sys
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from daemon.errors import CommandError

PAVE_SIGNATURE = b"PaVE"
READ_CHUNK = 1 << 16


@dataclass(frozen=True, slots=True)
class Picture:
    """One BGR image and where it came from (a file name, ``file.mp4#42``, ``drone#17``)."""

    label: str
    image: np.ndarray


def image_files(paths: list[str]) -> Iterator[Picture]:
    for name in paths:
        path = Path(name)
        if not path.is_file():
            raise CommandError(f"{name}: no such image file")
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise CommandError(f"{name}: not an image OpenCV can read (use PNG, JPEG, BMP or TIFF)")
        yield Picture(str(path), image)


def video_file(name: str, every: int = 1) -> Iterator[Picture]:
    """Decoded frames of a recording (every ``every``-th one)."""
    path = Path(name)
    if not path.is_file():
        raise CommandError(f"--video {name}: no such file")
    with path.open("rb") as handle:
        head = handle.read(4096)
    if PAVE_SIGNATURE in head:
        yield from _pave_file(path, every)
    else:
        yield from _container_file(path, every)


def _pave_file(path: Path, every: int) -> Iterator[Picture]:
    from drivers.ardrone2.pave import PaveFramer
    from drivers.ardrone2.video import H264Decoder

    framer, decoder = PaveFramer(), H264Decoder()
    count = 0
    with path.open("rb") as handle:
        while chunk := handle.read(READ_CHUNK):
            for frame in framer.feed(chunk):
                for picture in decoder.decode(frame):
                    if count % every == 0:
                        yield Picture(f"{path.name}#{picture.frame_number}", picture.image)
                    count += 1
    if count == 0:
        raise CommandError(f"--video {path}: PaVE stream held no decodable frame (it needs at least one IDR frame)")


def _container_file(path: Path, every: int) -> Iterator[Picture]:
    import av

    try:
        container = av.open(str(path))
    except (av.error.FFmpegError, OSError) as error:
        raise CommandError(f"--video {path}: not a video file PyAV can open ({error})") from None
    count = 0
    with container:
        if not container.streams.video:
            raise CommandError(f"--video {path}: the file has no video stream")
        try:
            for index, frame in enumerate(container.decode(video=0)):
                if index % every == 0:
                    yield Picture(f"{path.name}#{index}", frame.to_ndarray(format="bgr24"))
                count += 1
        except av.error.FFmpegError as error:
            if count == 0:
                raise CommandError(f"--video {path}: cannot decode: {error}") from None
    if count == 0:
        raise CommandError(f"--video {path}: no frames decoded")


async def drone_pictures(host: str, config: str | None, limit_s: float, every: int = 1,
                         first_frame_timeout_s: float = 10.0, min_interval_s: float = 0.0) -> AsyncIterator[Picture]:
    """Frames of the bottom camera, live, for ``limit_s`` seconds (every ``every``-th one, and no two
    closer than ``min_interval_s``: the stream's rate depends on the link).

    The driver selects the bottom camera (``[driver] video_channel``) and
    decodes the PaVE/H.264 stream; a drone that sends no picture within
    ``first_frame_timeout_s`` is an error, not a hang.
    """
    try:
        from drivers.ardrone2.drone import Drone
    except ImportError as error:
        raise CommandError(f"--drone needs the AR.Drone driver, which is not available: {error}") from None
    from daemon.settings import load_settings

    settings = load_settings(config)
    loop = asyncio.get_running_loop()
    count = 0
    last_kept = -math.inf
    async with Drone(settings.driver, host=host) as drone:  # ports and camera channel from [driver]
        await _hold_if_flying(drone, host)
        frames = drone.video().__aiter__()
        deadline = math.inf  # the interval starts with the first picture, however long the stream takes to open
        while (remaining := deadline - loop.time()) > 0:
            try:
                async with asyncio.timeout(first_frame_timeout_s if count == 0 else remaining):
                    frame = await anext(frames)
            except TimeoutError:
                if count == 0:
                    raise CommandError(f"--drone {host}: no video picture within {first_frame_timeout_s:.0f} s; is the "
                                       "drone's video stream (TCP port [driver.ports] video) reachable?") from None
                return
            except StopAsyncIteration:
                return
            if count == 0:
                deadline = loop.time() + limit_s
            if count % every == 0 and loop.time() - last_kept >= min_interval_s:
                last_kept = loop.time()
                yield Picture(f"drone#{frame.frame_number}", frame.image)
            count += 1


async def _hold_if_flying(drone, host: str) -> None:
    """A field tool only watches: joining a drone in the air must not land it.

    The driver's keep-alive sends REF without the take-off bit, which a flying
    AR.Drone obeys by landing; so when navdata says FLYING the bit is set and
    the drone keeps hovering (after we disconnect its watchdog hovers it too).
    """
    from drivers.ardrone2.navdata import DroneState

    nav = drone.latest
    if nav is not None and DroneState.FLYING in nav.state and DroneState.EMERGENCY not in nav.state:
        await drone.takeoff()
        print(f"note: the drone at {host} is flying; holding it in the air while the pictures are taken", file=sys.stderr)
