"""A minimal AR.Drone 2.0 client written from SPEC §4 alone: raw sockets and struct, none of our driver.

It exists to keep the simulator honest: if the simulator only worked with
our own driver, both could share the same misunderstanding of the protocol.
"""

from __future__ import annotations

import socket
import struct
import time
from dataclasses import dataclass

NAVDATA_HEADER = 0x55667788
REF_LAND = 0x11540000
REF_TAKEOFF = REF_LAND | 0x200
REF_EMERGENCY = REF_LAND | 0x100
BIT_FLYING, BIT_NAVDATA_DEMO, BIT_BOOTSTRAP, BIT_COM_WATCHDOG, BIT_EMERGENCY = 1 << 0, 1 << 10, 1 << 11, 1 << 30, 1 << 31


def float_bits(value: float) -> int:
    """PCMD floats travel as the signed 32-bit integer with the same bit pattern."""
    return struct.unpack("<i", struct.pack("<f", value))[0]


@dataclass
class Packet:
    state: int
    sequence: int
    options: dict[int, bytes]

    @property
    def demo(self) -> tuple | None:
        """(ctrl_state, battery, theta, phi, psi, altitude_mm, vx, vy, vz) from option 0, if present."""
        payload = self.options.get(0)
        return None if payload is None else struct.unpack_from("<IIfffifff", payload, 0)


def parse(data: bytes) -> Packet:
    header, state, sequence, _vision = struct.unpack_from("<IIII", data, 0)
    assert header == NAVDATA_HEADER, hex(header)
    options: dict[int, bytes] = {}
    offset = 16
    while True:
        tag, size = struct.unpack_from("<HH", data, offset)
        if tag == 0xFFFF:
            (checksum,) = struct.unpack_from("<I", data, offset + 4)
            assert size == 8 and offset + 8 == len(data)
            assert checksum == sum(data[:offset]) & 0xFFFFFFFF, "checksum"
            return Packet(state, sequence, options)
        options[tag] = data[offset + 4 : offset + size]
        offset += size


class ForeignClient:
    def __init__(self, host: str, at_port: int, navdata_port: int) -> None:
        self.at_address = (host, at_port)
        self.navdata_address = (host, navdata_port)
        self.at = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.nav = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.nav.bind((host, 0))
        self.nav.settimeout(1.0)
        self.sequence = 0
        self.last: Packet | None = None

    def close(self) -> None:
        self.at.close()
        self.nav.close()

    def handshake(self) -> Packet:
        self.nav.sendto(b"\x01\x00\x00\x00", self.navdata_address)
        data, _ = self.nav.recvfrom(4096)
        self.last = parse(data)
        return self.last

    def handshake_raw(self) -> bytes:
        self.nav.sendto(b"\x01\x00\x00\x00", self.navdata_address)
        data, _ = self.nav.recvfrom(4096)
        self.last = parse(data)
        return data

    def send(self, *commands: str) -> None:
        text = ""
        for command in commands:
            self.sequence += 1
            name, _, rest = command.partition("=")
            text += f"AT*{name}={self.sequence}{',' + rest if rest else ''}\r"
        self.at.sendto(text.encode("ascii"), self.at_address)

    def ref(self, bits: int) -> str:
        return f"REF={bits}"

    def pcmd(self, roll: float = 0.0, pitch: float = 0.0, gaz: float = 0.0, yaw: float = 0.0, hover: bool = False) -> str:
        if hover:
            return "PCMD=0,0,0,0,0"
        return "PCMD=1," + ",".join(str(float_bits(v)) for v in (roll, pitch, gaz, yaw))

    def drain(self) -> Packet | None:
        """Read every navdata packet waiting; keep the newest."""
        self.nav.settimeout(0.0)
        try:
            while True:
                data, _ = self.nav.recvfrom(4096)
                self.last = parse(data)
        except (BlockingIOError, socket.timeout):
            pass
        finally:
            self.nav.settimeout(1.0)
        return self.last

    def until(self, predicate, timeout_s: float, *commands: str, rate_hz: float = 30.0) -> Packet:  # noqa: ANN001
        """Send the commands at ~30 Hz, reading navdata, until ``predicate(packet)``; AssertionError after ``timeout_s``."""
        end = time.monotonic() + timeout_s
        while True:
            if commands:
                self.send(*commands)
            time.sleep(1.0 / rate_hz)
            packet = self.drain()
            if packet is not None and predicate(packet):
                return packet
            assert time.monotonic() < end, f"no such navdata within {timeout_s:g} s; last {packet}"

    def fly(self, seconds: float, *commands: str, rate_hz: float = 30.0) -> Packet | None:
        """Send the commands at the SDK's ~30 Hz for ``seconds``, reading navdata as it comes."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.send(*commands)
            time.sleep(1.0 / rate_hz)
            self.drain()
        return self.last
