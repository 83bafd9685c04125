"""Simulator speed: camera render + H.264/PaVE encode per 640×360 frame, and lock-step speed-up.

The camera is rendered along a descent from 10 m to 0.3 m over the pad with
tilt and yaw changing (every mip level and every plane is exercised); each
figure is the median over the frames of one run, a frame's render time the
fastest of ``--repeat`` renders of it (other load only ever adds time). ``speedup`` is simulated
seconds per wall second of the in-process simulation with navdata at the
demo rate and, separately, with every video frame rendered and encoded.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

from daemon.settings import load_settings
from drivers.simulator.simulation import Simulation
from drivers.simulator.video import PaveEncoder
from estimation.frames import body_to_pad


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=150, help="frames to render and encode (default 150)")
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds for the speed-up figures")
    parser.add_argument("--scenario", default="default")
    parser.add_argument("--repeat", type=int, default=3, help="renders per pose; the fastest counts (default 3)")


def _ms(values: list[float]) -> float:
    return round(statistics.median(values) * 1000.0, 3)


def run(args: argparse.Namespace) -> dict:
    settings = load_settings(getattr(args, "config", None))
    sim = Simulation(settings, args.scenario, seed=1)
    video = settings.sim.video
    scene = sim.scene  # textures are built once, outside the timing
    camera = sim.camera
    encoder = PaveEncoder(camera.width, camera.height, video.fps, max(1, round(video.fps * video.idr_interval_s)), video.crf, video.preset)
    rng = np.random.default_rng(1)
    render_s, encode_s, total_s, cpu_s, sizes = [], [], [], [], []
    for i in range(args.frames):
        f = i / max(1, args.frames - 1)
        height = 10.0 * (1 - f) + 0.3 * f
        position = np.array([0.3 * math.sin(3 * f), -0.2 * math.cos(2 * f), height])
        r_lb = body_to_pad(0.08 * math.sin(7 * f), 0.06 * math.cos(5 * f), 2.0 * f)
        # Best of a few renders of the same pose: other processes on a shared machine only ever add time.
        best = best_cpu = math.inf
        for _ in range(args.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            image = scene.render(camera, position, r_lb, time_s=i / video.fps, rng=rng)
            best, best_cpu = min(best, time.perf_counter() - t0), min(best_cpu, time.process_time() - c0)
        t1, c1 = time.perf_counter(), time.process_time()
        packets = encoder.encode(image, i, int(1000 * i / video.fps))
        t2, c2 = time.perf_counter(), time.process_time()
        render_s.append(best)
        encode_s.append(t2 - t1)
        total_s.append(best + t2 - t1)
        cpu_s.append(best_cpu + c2 - c1)
        sizes.append(sum(len(p) for p in packets))
    encoder.close()
    return {
        "frame": f"{camera.width}x{camera.height}",
        "frames": args.frames,
        "render_ms": _ms(render_s),
        "encode_ms": _ms(encode_s),
        "render_encode_ms": _ms(total_s),
        "render_encode_p90_ms": round(float(np.percentile(total_s, 90)) * 1000.0, 3),
        "target_ms": 10.0,
        # CPU time of all threads per render + encode: the share of the machine the video costs (coarse: the
        # process clock ticks in milliseconds), less sensitive than wall time to what else loads the machine.
        "render_encode_cpu_ms": _ms(cpu_s),
        "mean_bytes_per_frame": round(float(np.mean(sizes))),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "speedup_navdata_only": _speedup(settings, args, with_video=False),
        "speedup_with_video": _speedup(settings, args, with_video=True),
    }


def _speedup(settings, args: argparse.Namespace, with_video: bool) -> float:
    """Simulated seconds per wall second: physics at 200 Hz, demo navdata built when due, frames if asked."""
    sim = Simulation(settings, args.scenario, seed=2)
    sim.apply_datagram(b'AT*CONFIG=1,"general:navdata_demo","TRUE"\rAT*CONFIG=2,"video:video_channel","1"\r')
    encoder = None
    if with_video:
        v = settings.sim.video
        encoder = PaveEncoder(sim.camera.width, sim.camera.height, v.fps, max(1, round(v.fps * v.idr_interval_s)), v.crf, v.preset)
        sim.render_frame()
    start = time.perf_counter()
    ticks = int(round(args.seconds / sim.dt))
    sequence = 3
    for i in range(ticks):
        if i % 6 == 0:
            sim.apply_datagram(f"AT*REF={sequence},290718208\rAT*PCMD={sequence + 1},0,0,0,0,0\r".encode())
            sequence += 2
        due = sim.tick()
        if due.navdata:
            sim.navdata_packet()
        if due.frame and encoder is not None:
            encoder.encode(sim.render_frame(), sim.frame_index, int(sim.time_s * 1000))
    wall = time.perf_counter() - start
    if encoder is not None:
        encoder.close()
    return round(args.seconds / wall, 2)
