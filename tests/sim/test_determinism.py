"""Same seed, same scenario, same commands → byte-identical navdata and identical frames."""

from __future__ import annotations

import hashlib
import socket
import struct
import time

import pytest


from drivers.simulator.simulation import Simulation
from tests.sim.conftest import served
from tests.sim.foreign import REF_TAKEOFF, ForeignClient
from tests.sim.pilot import Pilot


def scripted_run(settings, seed: int, scenario: str = "wind") -> tuple[list[bytes], list[str]]:
    sim = Simulation(settings, scenario, seed=seed)
    pilot = Pilot(sim)
    pilot.setup(demo=False)  # full navdata: every option, 200 Hz
    pilot.send(pilot.at.config("video:video_channel", "1"))
    frames = []

    def grab(s: Simulation) -> None:
        if s.ticks % 20 == 0:
            frames.append(hashlib.sha256(s.render_frame().tobytes()).hexdigest())

    pilot.fly(1.0, every_tick=grab)
    pilot.fly(1.0, flu=(0.2, 0.3, 0.1, -0.2), every_tick=grab)
    return pilot.packets, frames


def test_in_process_runs_are_reproducible_from_the_seed(settings):
    packets_a, frames_a = scripted_run(settings, seed=7)
    packets_b, frames_b = scripted_run(settings, seed=7)
    assert len(packets_a) == 400 and packets_a == packets_b
    assert len(frames_a) == 20 and frames_a == frames_b
    packets_c, frames_c = scripted_run(settings, seed=8)
    assert packets_c != packets_a and frames_c != frames_a  # the seed matters (noise, gusts)


def fast_session(settings, seed: int) -> tuple[list[bytes], bytes, int]:
    """Drive a --fast server from a foreign client as fast as it answers; collect navdata and video bytes."""
    with served(settings, "default", seed=seed, fast=True) as (server, ports):
        client = ForeignClient("127.0.0.1", ports.at, ports.navdata)
        video = socket.create_connection(("127.0.0.1", ports.video))
        video.settimeout(0.0)
        while not server.video.writers:  # the accept is asynchronous: start the script once the stream is attached
            time.sleep(0.001)
        client.nav.settimeout(2.0)
        navdata = [client.handshake_raw()]
        stream = b""
        client.send('CONFIG="general:navdata_demo","TRUE"', 'CONFIG="video:video_channel","1"', "CTRL=5,0")
        wall = time.monotonic()
        datagrams = 300  # 300 × 35 ms = 10.5 s of simulated flight
        for i in range(1, datagrams):
            while server.processed < i - 20 and time.monotonic() - wall < 60:  # stay a little ahead, not a kernel buffer ahead
                time.sleep(0.0005)
            client.send(client.ref(REF_TAKEOFF), client.pcmd(hover=True) if i < 150 else client.pcmd(pitch=-0.2, gaz=0.2))
            while True:  # lock-step: read what this datagram produced before sending the next
                client.nav.settimeout(0.0)
                try:
                    data, _ = client.nav.recvfrom(4096)
                    navdata.append(data)
                except (BlockingIOError, socket.timeout):
                    break
            try:
                stream += video.recv(1 << 20)
            except BlockingIOError:
                pass
        video.settimeout(0.05)
        deadline = time.monotonic() + 30.0
        while server.processed < datagrams and time.monotonic() < deadline:
            try:  # keep reading: the server waits for its TCP clients before taking the next datagram
                stream += video.recv(1 << 20)
            except socket.timeout:
                pass
        wall = time.monotonic() - wall
        assert server.processed == server.datagrams == datagrams
        while True:
            try:
                chunk = video.recv(1 << 20)
            except socket.timeout:
                break
            if not chunk:
                break
            stream += chunk
        client.nav.settimeout(0.2)
        try:
            while True:
                navdata.append(client.nav.recvfrom(4096)[0])
        except socket.timeout:
            pass
        video.close()
        client.close()
        simulated = server.sim.time_s
    last_timestamp_ms = _frames(stream)[-1][1]
    latency = settings.sim.video.latency_ms / 1000.0
    # Frames leave ~100 ms (simulated) after capture: the newest one received was taken that long before the end.
    assert simulated - latency - 0.04 <= last_timestamp_ms / 1000.0 <= simulated - latency + 1e-3
    return navdata, stream, simulated / wall


def _frames(stream: bytes) -> list[tuple[int, int, bytes]]:
    out, offset = [], 0
    while offset + 64 <= len(stream):
        header_size, payload_size = struct.unpack_from("<HI", stream, offset + 6)
        frame_number, timestamp_ms = struct.unpack_from("<II", stream, offset + 20)
        out.append((frame_number, timestamp_ms, stream[offset + header_size: offset + header_size + payload_size]))
        offset += header_size + payload_size
    return out


@pytest.mark.realtime
def test_fast_mode_is_lock_step_and_byte_identical(settings):
    nav_a, video_a, speed_a = fast_session(settings, seed=5)
    nav_b, video_b, _ = fast_session(settings, seed=5)
    assert len(nav_a) > 100
    assert nav_a == nav_b
    frames_a, frames_b = _frames(video_a), _frames(video_b)
    assert len(frames_a) > 200 and frames_a == frames_b
    # How much faster than real time is a figure for `helideck bench sim`, not a pass/fail here (shared CI machines).
    print(f"fast mode: {speed_a:.1f}× real time with video")
