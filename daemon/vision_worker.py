"""Vision in a separate process, fed the latest frame only, restarted when it dies.

Why a process: a 640 × 360 frame can cost the thesis pipeline ~0.3 s of
CPU; in the daemon's process that would stall navdata, the control loop and
the emergency stop. Why latest-frame-only: a queue would grow whenever
vision is slower than video, and the controller would act on ever older
pictures. The parent writes each frame into one shared-memory slot guarded
by a sequence lock (no lock a killed child could leave held) and rings a
non-blocking doorbell pipe; the child copies the newest frame out, runs the
pipeline, and sends the result back with the frame's capture time, so the
estimator can compensate the latency. If the child dies the parent notices
at once (the process sentinel is a file descriptor in the event loop),
reports it, and starts a new one.
"""

from __future__ import annotations

import asyncio
import multiprocessing as mp
import multiprocessing.connection
import os
import pickle
import select
import signal
import struct
import time
import traceback
from collections import deque
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from daemon.components.rates import rate_over_window

# seq u64 (odd while the parent writes), width, height, channels u32, frame number u64,
# capture time, roll, pitch (f64).
_HEADER = struct.Struct("<QIIIQddd")
_HEADER_SIZE = 64
_DONE_TIMES_KEPT = 1000  # result times kept for fps(): 30 s of results at 30 fps


class VisionWorkerSettings(BaseModel):
    """``[daemon.vision_worker]``: size of the frame slot and how results come back."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    max_width: int = Field(gt=0, description="largest frame the slot holds, px")
    max_height: int = Field(gt=0)
    jpeg_quality: int = Field(ge=10, le=100, description="quality of the annotated frame sent back")
    annotate: bool = Field(description="draw the detected features for the console")
    restart_delay_s: float = Field(ge=0.0, le=10.0, description="pause before restarting a dead worker")
    start_timeout_s: float = Field(gt=0.0, description="how long a new worker may take to import and build its pipeline")
    nice: int = Field(ge=0, le=19, description="CPU niceness added to the worker: a saturated pipeline must never starve control or the emergency stop")
    opencv_threads: int = Field(ge=1, le=64, description="OpenCV's thread pool in the worker: its helper threads cost CPU the daemon and the e-stop need")


@dataclass(frozen=True, slots=True)
class FrameMeta:
    frame_number: int
    capture_t: float  # s, daemon clock when the frame arrived
    roll: float  # rad, navdata attitude at capture
    pitch: float


@dataclass(frozen=True, slots=True)
class VisionOutput:
    """One processed frame: the pipeline's result (None when the pad was not found or it failed)."""

    meta: FrameMeta
    result: Any
    duration_s: float  # CPU time the pipeline took in the worker
    done_t: float  # s, daemon clock when the result arrived back
    error: str | None = None  # the pipeline raised: message, the worker keeps running


@dataclass(frozen=True, slots=True)
class VisionPicture:
    """The console's picture of a processed frame, annotated: sent after its result, so no fix waits on a JPEG."""

    meta: FrameMeta
    jpeg: bytes


@dataclass(frozen=True, slots=True)
class WorkerDied:
    """The worker process exited; a new one is being started (dead reckoning meanwhile)."""

    exitcode: int | None
    at: float


@dataclass(frozen=True, slots=True)
class WorkerStarted:
    pid: int
    at: float


WorkerEvent = VisionOutput | VisionPicture | WorkerDied | WorkerStarted

# A picklable callable that builds the pipeline inside the worker; the
# pipeline is ``process(image_bgr, attitude, timestamp) -> result`` and may
# offer ``annotate(image_bgr, result) -> image_bgr``.
PipelineFactory = Callable[[], Any]


# --------------------------------------------------------------------------- child side


def _child_main(factory: PipelineFactory, shm_name: str, doorbell: mp.connection.Connection, results: mp.connection.Connection, settings: VisionWorkerSettings) -> None:
    import cv2

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when we stop
    if settings.nice:
        os.nice(settings.nice)
    cv2.setNumThreads(settings.opencv_threads)
    jpeg_quality, annotate = settings.jpeg_quality, settings.annotate
    shm = shared_memory.SharedMemory(name=shm_name)
    try:
        pipeline = factory()
        results.send(("ready", os.getpid()))
        doorbell_fd = doorbell.fileno()
        last_seq = 0
        parent = os.getppid()
        while True:
            ready, _, _ = select.select([doorbell_fd], [], [], 0.5)
            if os.getppid() != parent:
                return  # orphaned: the daemon is gone
            if ready:
                try:
                    if not os.read(doorbell_fd, 4096):
                        return  # parent closed the doorbell
                except BlockingIOError:
                    pass
            taken = _read_slot(shm.buf)
            if taken is None or taken[0] == last_seq:
                continue
            last_seq, meta, image = taken
            started = time.process_time()
            error = None
            result = None
            try:
                result = pipeline.process(image, (meta.roll, meta.pitch), meta.capture_t)
            except Exception as exc:  # one bad frame must not kill vision
                error = f"{type(exc).__name__}: {exc}"
            # The fix goes out first: the control loop acts on it while the console's picture is drawn and encoded.
            results.send(("result", meta, result, time.process_time() - started, error))
            try:
                shown = pipeline.annotate(image, result) if annotate and result is not None and hasattr(pipeline, "annotate") else image
                ok, encoded = cv2.imencode(".jpg", shown, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
            except Exception as exc:  # a drawing bug costs the picture, never the fix
                results.send(("picture_error", f"annotating frame {meta.frame_number}: {type(exc).__name__}: {exc}"))
            else:
                if ok:
                    results.send(("picture", meta, encoded.tobytes()))
    except (BrokenPipeError, EOFError, KeyboardInterrupt):
        return
    except Exception:
        try:
            results.send(("fatal", traceback.format_exc()))
        except Exception:
            pass
        raise
    finally:
        shm.close()


def _read_slot(buf: memoryview) -> tuple[int, FrameMeta, np.ndarray] | None:
    """Copy the newest frame out under the sequence lock; None if none yet or torn twice."""
    for _ in range(3):
        seq, width, height, channels, number, capture_t, roll, pitch = _HEADER.unpack_from(buf, 0)
        if seq == 0 or seq % 2:
            if seq == 0:
                return None
            time.sleep(0.0005)
            continue
        size = width * height * channels
        image = np.frombuffer(buf, dtype=np.uint8, count=size, offset=_HEADER_SIZE).reshape(height, width, channels).copy()
        if _HEADER.unpack_from(buf, 0)[0] == seq:
            return seq, FrameMeta(number, capture_t, roll, pitch), image
    return None


# --------------------------------------------------------------------------- parent side


def take_messages(inbox: bytearray) -> list[bytes]:
    """The complete messages at the front of ``inbox`` (removed from it); a partial one stays for the next read.

    multiprocessing frames each message with a 4-byte big-endian length (-1,
    then 8 bytes, beyond 2 GiB) before its pickle.
    """
    messages = []
    while len(inbox) >= 4:
        size = struct.unpack_from("!i", inbox, 0)[0]
        header = 4
        if size == -1:
            if len(inbox) < 12:
                break
            size = struct.unpack_from("!Q", inbox, 4)[0]
            header = 12
        if len(inbox) < header + size:
            break
        messages.append(bytes(inbox[header : header + size]))
        del inbox[: header + size]
    return messages


class VisionWorker:
    """Owns the worker process; ``submit`` never blocks, ``events`` yields results and restarts."""

    def __init__(self, factory: PipelineFactory, settings: VisionWorkerSettings, name: str = "vision") -> None:
        self._factory = factory
        self._settings = settings
        self.pipeline_name = name
        size = _HEADER_SIZE + settings.max_width * settings.max_height * 3
        self._shm = shared_memory.SharedMemory(create=True, size=size)
        _HEADER.pack_into(self._shm.buf, 0, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0)
        self._seq = 0
        self._context = mp.get_context("spawn")
        self._process: mp.process.BaseProcess | None = None
        self._doorbell_w: mp.connection.Connection | None = None
        self._results_r: mp.connection.Connection | None = None
        self._events: asyncio.Queue[WorkerEvent] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._closing = False
        self._unconsumed = False
        self._supervisor: asyncio.Task | None = None
        self._ready: asyncio.Event | None = None
        self.restarts = 0
        self.frames_submitted = 0
        self.frames_skipped = 0
        self.last_latency_s: float | None = None
        self._done_times: deque[float] = deque(maxlen=_DONE_TIMES_KEPT)
        self.last_error: str | None = None
        self._inbox = bytearray()  # partial result bytes from the worker

    # -- lifecycle

    async def __aenter__(self) -> "VisionWorker":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self, wait_ready: bool = True) -> None:
        self._loop = asyncio.get_running_loop()
        self._events = asyncio.Queue(maxsize=256)
        self._ready = asyncio.Event()
        self._spawn()
        self._supervisor = asyncio.create_task(self._supervise(), name="vision-worker-supervisor")
        if wait_ready:
            await self.wait_ready()

    async def wait_ready(self) -> None:
        try:
            async with asyncio.timeout(self._settings.start_timeout_s):
                await self._ready.wait()
        except TimeoutError:
            raise RuntimeError(f"vision worker did not start within {self._settings.start_timeout_s:g} s: {self.last_error or 'no message'}") from None

    async def close(self) -> None:
        self._closing = True
        if self._supervisor is not None:
            self._supervisor.cancel()
            try:
                await self._supervisor
            except asyncio.CancelledError:
                pass
        self._stop_process()
        self._shm.close()
        try:
            self._shm.unlink()
        except FileNotFoundError:
            pass

    def _spawn(self) -> None:
        doorbell_r, doorbell_w = self._context.Pipe(duplex=False)
        results_r, results_w = self._context.Pipe(duplex=False)
        os.set_blocking(doorbell_w.fileno(), False)
        os.set_blocking(results_r.fileno(), False)
        self._inbox = bytearray()
        process = self._context.Process(
            target=_child_main,
            args=(self._factory, self._shm.name, doorbell_r, results_w, self._settings),
            name="helideck-vision",
            daemon=True,
        )
        process.start()
        doorbell_r.close()
        results_w.close()
        self._process = process
        self._doorbell_w = doorbell_w
        self._results_r = results_r
        self._ready.clear()
        self._loop.add_reader(results_r.fileno(), self._on_result_readable)

    def _stop_process(self) -> None:
        if self._results_r is not None:
            try:
                self._loop.remove_reader(self._results_r.fileno())
            except (ValueError, OSError):
                pass
        for conn in (self._doorbell_w, self._results_r):
            if conn is not None:
                try:
                    conn.close()
                except OSError:
                    pass
        self._doorbell_w = self._results_r = None
        if self._process is not None:
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(1.0)
                if self._process.is_alive():
                    self._process.kill()
            self._process.join(1.0)
            self._process = None

    async def _supervise(self) -> None:
        """Wait on the process sentinel; on death report, pause, respawn."""
        while not self._closing:
            process = self._process
            died = asyncio.Event()
            self._loop.add_reader(process.sentinel, died.set)
            try:
                await died.wait()
            finally:
                self._loop.remove_reader(process.sentinel)
            if self._closing:
                return
            process.join(0.1)
            exitcode = process.exitcode
            self._drain_results()
            self._stop_process()
            self._emit(WorkerDied(exitcode, self._loop.time()))
            await asyncio.sleep(self._settings.restart_delay_s)
            self.restarts += 1
            self._spawn()

    # -- frames in

    def submit(self, image: np.ndarray, meta: FrameMeta) -> None:
        """Overwrite the slot with this frame; the worker takes the newest when it is free."""
        height, width = image.shape[:2]
        channels = 1 if image.ndim == 2 else image.shape[2]
        if width > self._settings.max_width or height > self._settings.max_height:
            raise ValueError(f"frame {width}x{height} exceeds the vision slot {self._settings.max_width}x{self._settings.max_height}")
        buf = self._shm.buf
        self._seq += 1  # odd: writing
        struct.pack_into("<Q", buf, 0, self._seq)
        np.frombuffer(buf, dtype=np.uint8, count=image.size, offset=_HEADER_SIZE)[:] = np.ascontiguousarray(image, dtype=np.uint8).reshape(-1)
        self._seq += 1  # even: complete
        _HEADER.pack_into(buf, 0, self._seq, width, height, channels, meta.frame_number, meta.capture_t, meta.roll, meta.pitch)
        self.frames_submitted += 1
        if self._unconsumed:
            self.frames_skipped += 1
        self._unconsumed = True
        if self._doorbell_w is not None:
            try:
                os.write(self._doorbell_w.fileno(), b"\x01")
            except (BlockingIOError, BrokenPipeError, OSError):
                pass  # the worker is busy (bell already ringing) or being restarted

    # -- results out

    def _on_result_readable(self) -> None:
        self._drain_results()

    def _drain_results(self) -> None:
        """Read whatever bytes are there, never wait for the rest of a message.

        ``Connection.recv`` would block the event loop until a half-written
        result is complete — for as long as the (lower-priority) worker stays
        descheduled. Instead the bytes are buffered and only complete frames
        (multiprocessing's 4-byte big-endian length prefix, then the pickle)
        are decoded.
        """
        conn = self._results_r
        if conn is None:
            return
        fd = conn.fileno()
        while True:
            try:
                chunk = os.read(fd, 1 << 20)
            except BlockingIOError:
                break
            except OSError:
                chunk = b""
            if not chunk:  # the worker is gone; the supervisor restarts it
                try:
                    self._loop.remove_reader(fd)
                except (ValueError, OSError):
                    pass
                break
            self._inbox += chunk
        for payload in take_messages(self._inbox):
            try:
                message = pickle.loads(payload)
            except Exception as error:  # a result type the parent cannot import: report, keep going
                self.last_error = f"undecodable worker message: {type(error).__name__}: {error}"
                continue
            self._on_message(message)

    def _on_message(self, message: tuple) -> None:
        now = self._loop.time()
        kind = message[0]
        if kind == "ready":
            self._ready.set()
            self._emit(WorkerStarted(message[1], now))
        elif kind == "result":
            _, meta, result, duration, error = message
            self._unconsumed = False
            self.last_latency_s = now - meta.capture_t
            self._done_times.append(now)
            if error is not None:
                self.last_error = error
            self._emit(VisionOutput(meta, result, duration, now, error))
        elif kind == "picture":
            self._emit(VisionPicture(message[1], message[2]))
        elif kind == "picture_error":
            self.last_error = message[1]
        elif kind == "fatal":
            self.last_error = message[1].strip().splitlines()[-1]

    def _emit(self, event: WorkerEvent) -> None:
        if self._events.full():  # nobody is listening: drop the oldest, never grow
            self._events.get_nowait()
        self._events.put_nowait(event)

    async def events(self) -> AsyncIterator[WorkerEvent]:
        while True:
            yield await self._events.get()

    # -- status

    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process is not None and self._process.is_alive() else None

    @property
    def alive(self) -> bool:
        return self._process is not None and self._process.is_alive() and self._ready.is_set()

    def fps(self, now: float, window_s: float = 3.0) -> float:
        """Results per second over the ``window_s`` ending at ``now``."""
        return rate_over_window(self._done_times, now, window_s)

    def kill(self) -> None:
        """SIGKILL the worker (fault injection); the supervisor restarts it."""
        pid = self.pid
        if pid is not None:
            os.kill(pid, signal.SIGKILL)
