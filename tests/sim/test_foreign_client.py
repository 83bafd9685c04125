"""Acceptance: a client that is not ours flies the simulator over real loopback sockets (SPEC §4 only)."""

from __future__ import annotations

import pytest

import socket
import struct
import time

import av
import cv2
import numpy as np

from tests.sim.foreign import BIT_BOOTSTRAP, BIT_EMERGENCY, BIT_FLYING, BIT_NAVDATA_DEMO, REF_EMERGENCY, REF_LAND, REF_TAKEOFF, ForeignClient

HOVERING, FLYING, LANDED = 4, 3, 2

pytestmark = pytest.mark.realtime


def read_pave(sock: socket.socket, frames_wanted: int, client: ForeignClient, timeout_s: float = 30.0) -> list[np.ndarray]:
    """Read the video port (keeping the drone fed with commands) until ``frames_wanted`` pictures decode from the first IDR."""
    buffer = b""
    end = time.monotonic() + timeout_s
    sock.settimeout(0.05)
    while True:
        client.send(client.ref(REF_TAKEOFF), client.pcmd(hover=True))
        try:
            buffer += sock.recv(1 << 16)
        except socket.timeout:
            pass
        client.drain()
        frames = _decode_pave(buffer)
        if len(frames) >= frames_wanted:
            return frames
        assert time.monotonic() < end, f"only {len(frames)} pictures within {timeout_s:g} s"


def _decode_pave(buffer: bytes) -> list[np.ndarray]:
    decoder = av.CodecContext.create("h264", "r")
    frames, offset, seen_idr = [], 0, False
    while offset + 64 <= len(buffer):
        assert buffer[offset:offset + 4] == b"PaVE"
        header_size, payload_size = struct.unpack_from("<HI", buffer, offset + 6)
        width, height = struct.unpack_from("<HH", buffer, offset + 16)  # display size (encoded is 640×368)
        frame_type = buffer[offset + 30]
        assert header_size == 64 and (width, height) == (640, 360)
        if offset + header_size + payload_size > len(buffer):
            break
        seen_idr = seen_idr or frame_type == 1
        if seen_idr:
            for packet in decoder.parse(buffer[offset + header_size: offset + header_size + payload_size]):
                frames.extend(f.to_ndarray(format="bgr24") for f in decoder.decode(packet))
        offset += header_size + payload_size
    return frames


def test_foreign_client_handshakes_takes_off_climbs_and_sees_the_pad(sim_server, settings):
    server, ports = sim_server
    client = ForeignClient("127.0.0.1", ports.at, ports.navdata)
    try:
        first = client.handshake()
        assert first.state & BIT_BOOTSTRAP and not first.options  # bootstrap: state only, until navdata_demo is set
        client.send('CONFIG="general:navdata_demo","TRUE"', 'CONFIG="video:video_channel","1"')
        # The deadlines below are only deadlines: how fast the drone climbs (in simulated time) is
        # tests/sim/test_flight.py's to check; here, that a foreign client over real sockets gets there.
        packet = client.until(lambda p: p.state & BIT_NAVDATA_DEMO and p.demo is not None, 10)
        assert packet.demo[0] >> 16 == LANDED and packet.demo[5] < 30
        client.send("CTRL=5,0")

        packet = client.until(lambda p: p.demo[5] > 850, 30, client.ref(REF_TAKEOFF), client.pcmd(hover=True))
        packet = client.until(lambda p: p.demo[0] >> 16 == HOVERING, 30, client.ref(REF_TAKEOFF), client.pcmd(hover=True))
        assert packet.state & BIT_FLYING
        assert 850 < packet.demo[5] < 1250, packet.demo[5]

        before = packet.demo[5]
        climbing = client.until(lambda p: p.demo[0] >> 16 == FLYING, 10, client.ref(REF_TAKEOFF), client.pcmd(gaz=0.6))
        packet = client.until(lambda p: p.demo[5] > before + 400, 10, client.ref(REF_TAKEOFF), client.pcmd(gaz=0.6))
        assert climbing.demo[0] >> 16 == FLYING and packet.state & BIT_FLYING

        with socket.create_connection(("127.0.0.1", ports.video)) as video:
            frames = read_pave(video, 20, client)
        hsv = cv2.cvtColor(frames[-1], cv2.COLOR_BGR2HSV)
        green = cv2.inRange(hsv, (50, 150, 60), (70, 255, 140)).mean() / 255
        orange = cv2.inRange(hsv, (10, 150, 180), (25, 255, 255)).mean() / 255
        white = cv2.inRange(hsv, (0, 0, 215), (180, 40, 255)).mean() / 255
        assert green > 0.02 and orange > 0.001 and white > 0.002, (green, orange, white)

        with socket.create_connection(("127.0.0.1", ports.control), timeout=0.25) as control:
            # The dump goes to the control connections the simulator has accepted by the time CTRL=4 comes:
            # ask again until it answers, as the driver does (10 s deadline).
            deadline, text = time.monotonic() + 10.0, ""
            while not text:
                assert time.monotonic() < deadline, "no configuration dump on the control port"
                client.send("CTRL=4,0")
                try:
                    text = control.recv(1 << 16).decode("ascii")
                except socket.timeout:
                    pass
        assert "general:navdata_demo = TRUE" in text and "video:video_channel = 1" in text

        client.send(client.ref(REF_EMERGENCY))
        packet = client.until(lambda p: p.state & BIT_EMERGENCY, 10, client.ref(REF_LAND))
        assert not packet.state & BIT_FLYING
    finally:
        client.close()


def test_garbage_on_every_port_is_survived(sim_server):
    server, ports = sim_server
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for datagram in (b"\xff" * 2000, b"AT*PCMD=1,1,nan\r", b"AT*REF=\r", "AT*CONFIG=3,\"é\",\"x\"\r".encode(), b""):
            junk.sendto(datagram, ("127.0.0.1", ports.at))
        for _ in range(10):  # many navdata "clients": only the latest few are served
            other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            other.sendto(b"\x01\x00\x00\x00", ("127.0.0.1", ports.navdata))
            other.close()
        for port in (ports.video, ports.control, ports.truth):
            with socket.create_connection(("127.0.0.1", port)) as tcp:
                tcp.sendall(b"\x00garbage\r\n" * 1000)
        deadline = time.monotonic() + 10.0  # the simulator's thread reads the junk when it gets the interpreter
        while server.sim.stats.malformed < 4 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert server.sim.stats.malformed >= 4
        client = ForeignClient("127.0.0.1", ports.at, ports.navdata)
        packet = client.handshake()  # still answering
        assert packet.sequence > 0 and len(server.navdata_clients) <= 4
        client.close()
    finally:
        junk.close()


def test_video_arrives_about_a_tenth_of_a_second_after_capture(sim_server, settings):
    """Latency on the drone's own clocks: the frame's PaVE timestamp against navdata's time at arrival."""
    server, ports = sim_server
    client = ForeignClient("127.0.0.1", ports.at, ports.navdata)
    try:
        client.handshake()
        client.send('CONFIG="general:navdata_demo","FALSE"', 'CONFIG="video:video_channel","1"', "CTRL=5,0")
        lags = []
        with socket.create_connection(("127.0.0.1", ports.video)) as video:
            video.settimeout(0.02)
            buffer = b""
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                client.send(client.ref(REF_LAND), client.pcmd(hover=True))
                try:
                    buffer += video.recv(1 << 16)
                except socket.timeout:
                    continue
                packet = client.drain()
                if packet is None or 1 not in packet.options:
                    continue
                raw = struct.unpack("<I", packet.options[1])[0]
                now_s = (raw >> 21) + (raw & 0x1FFFFF) / 1e6  # navdata's time option: 11 bits of s, 21 of µs
                while len(buffer) >= 64:
                    header_size, payload_size = struct.unpack_from("<HI", buffer, 6)
                    if len(buffer) < header_size + payload_size:
                        break
                    timestamp_ms = struct.unpack_from("<I", buffer, 24)[0]
                    lags.append(now_s - timestamp_ms / 1000.0)
                    buffer = buffer[header_size + payload_size:]
        assert len(lags) >= 20
        latency = settings.sim.video.latency_ms / 1000.0
        print(f"video latency over {len(lags)} frames: min {min(lags) * 1000:.0f}, median {np.median(lags) * 1000:.0f} ms (configured {latency * 1000:.0f})")
        # Never sent before its latency has passed (10 ms for the navdata clock's pairing with the frame);
        # a loaded machine only adds to it, so the bound above is on the quickest frame: it shows the
        # configured latency whenever the simulator gets the core in time, once in the 3 s.
        assert min(lags) >= latency - 0.01, f"a frame came {min(lags) * 1000:.0f} ms after capture"
        assert min(lags) <= latency + 0.3, f"no frame within 300 ms of its latency (quickest {min(lags) * 1000:.0f} ms)"
    finally:
        client.close()
