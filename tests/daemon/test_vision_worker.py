"""The vision worker process: latest frame only, results carry capture time, restart on death."""

from __future__ import annotations

import asyncio
import functools

import numpy as np
import pytest

from daemon.vision_worker import FrameMeta, VisionOutput, VisionPicture, VisionWorker, WorkerDied, WorkerStarted
from tests.conftest import shipped_settings
from tests.daemon.pipelines import green_disc_frame, make_centroid, make_exit_on_red

WORKER = shipped_settings().daemon.vision_worker
SETTINGS = WORKER.model_copy(update={"max_width": 640, "max_height": 360, "restart_delay_s": 0.05})

pytestmark = pytest.mark.realtime


async def next_output(worker: VisionWorker, timeout: float = 10.0, kind: type = VisionOutput) -> VisionOutput:
    async def first() -> VisionOutput:
        async for event in worker.events():
            if isinstance(event, kind):
                return event

    return await asyncio.wait_for(first(), timeout)


async def result_then_picture(worker: VisionWorker, timeout: float = 10.0) -> tuple[VisionOutput, VisionPicture]:
    """A frame's result, then its picture: the fix never waits for the console's JPEG."""
    out = await next_output(worker, timeout)
    picture = await next_output(worker, timeout, VisionPicture)
    assert picture.meta == out.meta and picture.jpeg[:2] == b"\xff\xd8"
    return out, picture


async def test_result_matches_frame_and_carries_capture_time() -> None:
    async with VisionWorker(make_centroid, SETTINGS) as worker:
        assert worker.pid is not None and worker.alive
        loop = asyncio.get_running_loop()
        for u, v in [(100, 80), (500, 300)]:
            capture_t = loop.time()
            worker.submit(green_disc_frame(u, v), FrameMeta(7, capture_t, 0.01, -0.02))
            out, _ = await result_then_picture(worker)
            assert out.error is None
            assert out.meta == FrameMeta(7, capture_t, 0.01, -0.02)
            assert abs(out.result.u - u) < 1.0 and abs(out.result.v - v) < 1.0
            assert out.result.timestamp == capture_t
            assert out.done_t >= capture_t and worker.last_latency_s == pytest.approx(out.done_t - capture_t)


async def test_slow_worker_gets_latest_frame_never_a_backlog() -> None:
    """Feed 30 frames at 30 Hz while the worker needs 0.2 s of CPU each: it must skip to the newest, not queue."""
    busy_s = 0.2
    async with VisionWorker(functools.partial(make_centroid, busy_s), SETTINGS) as worker:
        loop = asyncio.get_running_loop()
        outputs: list[VisionOutput] = []
        newest_out = asyncio.Event()

        async def collect() -> None:
            async for event in worker.events():
                if isinstance(event, VisionOutput):
                    outputs.append(event)
                    if event.meta.frame_number == 29:
                        newest_out.set()

        collector = asyncio.create_task(collect())
        first_submitted = loop.time()
        for number in range(30):
            worker.submit(green_disc_frame(100 + 10 * number, 180), FrameMeta(number, loop.time(), 0.0, 0.0))
            await asyncio.sleep(1 / 30)
        # After the last submission the worker owes at most two frames (the one in hand, then frame 29):
        # 0.4 s of CPU. 60 s leaves it 1/150 of a core, far below what a niced process gets beside two hogs.
        await asyncio.wait_for(newest_out.wait(), 60)
        collector.cancel()
        numbers = [o.meta.frame_number for o in outputs]
        assert numbers == sorted(set(numbers)) and numbers[-1] == 29, numbers  # the last frame fed is processed, none twice
        # Each result costs at least busy_s of the worker's time, one after another: however loaded the machine,
        # no more results fit between the first submission and the last result. A queue would give all 30.
        span = outputs[-1].done_t - first_submitted
        assert len(numbers) <= span / busy_s + 1, f"{len(numbers)} results in {span:.2f} s at {busy_s} s each"
        assert len(numbers) < 30, "every frame was processed: a backlog, not latest-frame-only"
        assert worker.frames_skipped >= 30 - len(numbers) - 1
        for out in outputs:  # each result belongs to the frame it claims
            assert abs(out.result.u - (100 + 10 * out.meta.frame_number)) < 1.0


async def test_killed_worker_is_restarted_and_keeps_working() -> None:
    async with VisionWorker(make_centroid, SETTINGS) as worker:
        first_pid = worker.pid
        worker.kill()
        events = []

        async def until_started() -> None:
            async for event in worker.events():
                events.append(event)
                if isinstance(event, WorkerStarted) and any(isinstance(e, WorkerDied) for e in events):
                    return

        await asyncio.wait_for(until_started(), 20)
        died = [e for e in events if isinstance(e, WorkerDied)]
        assert died and died[0].exitcode == -9
        assert worker.restarts == 1 and worker.pid not in (None, first_pid)
        worker.submit(green_disc_frame(320, 180), FrameMeta(1, asyncio.get_running_loop().time(), 0.0, 0.0))
        out = await next_output(worker)
        assert abs(out.result.u - 320) < 1.0


async def test_worker_crashing_inside_the_pipeline_is_restarted() -> None:
    async with VisionWorker(make_exit_on_red, SETTINGS) as worker:
        red = np.zeros((360, 640, 3), np.uint8)
        red[:, :, 2] = 255
        worker.submit(red, FrameMeta(1, 0.0, 0.0, 0.0))

        async def until(kind):
            async for event in worker.events():
                if isinstance(event, kind):
                    return event

        died = await asyncio.wait_for(until(WorkerDied), 10)
        assert died.exitcode == 11
        await asyncio.wait_for(until(WorkerStarted), 20)
        worker.submit(green_disc_frame(200, 100), FrameMeta(2, 0.0, 0.0, 0.0))
        out = await next_output(worker)
        assert out.meta.frame_number == 2


async def test_oversized_frame_is_refused_with_a_clear_error() -> None:
    async with VisionWorker(make_centroid, SETTINGS) as worker:
        with pytest.raises(ValueError, match="exceeds the vision slot"):
            worker.submit(np.zeros((720, 1280, 3), np.uint8), FrameMeta(1, 0.0, 0.0, 0.0))


async def test_real_pipeline_runs_in_the_worker_on_a_rendered_frame(settings) -> None:
    """The configured pipeline, built inside the spawned worker from pickled settings, finds the pad."""
    from daemon.vision_factory import pipeline_factory
    from drivers.simulator.render import Scene
    from estimation.frames import body_to_pad

    camera = settings.camera(settings.vision.camera)
    scene = Scene.build(settings.pad)
    truth = np.array([0.12, -0.08, 1.4])
    image = scene.render(camera, truth, body_to_pad(0.0, 0.0, 0.3))
    async with VisionWorker(pipeline_factory(settings), WORKER.model_copy(update={"max_width": camera.width, "max_height": camera.height})) as worker:
        worker.submit(image, FrameMeta(1, 5.0, 0.0, 0.0))
        out, _ = await result_then_picture(worker, timeout=60)
    assert out.error is None, out.error
    estimate = out.result.estimate
    assert estimate is not None, out.result.note
    assert estimate.timestamp == 5.0
    assert np.linalg.norm(estimate.position - truth) < 0.05


def test_result_bytes_are_taken_only_as_whole_messages() -> None:
    """The parent reads whatever the pipe holds: a message split across reads waits for its rest, never blocks."""
    import pickle
    import struct

    from daemon.vision_worker import take_messages

    first, second = pickle.dumps(("result", 1)), pickle.dumps(("jpeg", b"\xff\xd8" * 500))
    wire = struct.pack("!i", len(first)) + first + struct.pack("!i", len(second)) + second
    inbox = bytearray()
    taken = []
    for start in range(0, len(wire), 7):  # any chunking the kernel chooses
        inbox += wire[start:start + 7]
        taken += take_messages(inbox)
    assert [pickle.loads(m) for m in taken] == [("result", 1), ("jpeg", b"\xff\xd8" * 500)] and not inbox
    inbox = bytearray(struct.pack("!i", len(first)) + first[:-1])
    assert take_messages(inbox) == [] and len(inbox) == 4 + len(first) - 1, "a partial message stays for the next read"
