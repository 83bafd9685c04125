"""A minimal AR.Drone 2.0 peer for the driver's loopback tests: real sockets on free ports.

It plays the drone's side just far enough to exercise the driver: answers
the navdata start packet, leaves bootstrap mode on ``general:navdata_demo``,
raises the command-ack bit on every CONFIG and clears it on ``CTRL=5``,
enters/leaves emergency on a rising edge of REF bit 8, dumps a configuration
on TCP after ``CTRL=4``, and streams recorded PaVE bytes on TCP. It records
every AT datagram with its arrival time so tests can check rates, sequence
numbers and latency. Navdata can be paused to provoke link loss.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

from drivers.ardrone2 import at
from drivers.ardrone2.control import format_config
from drivers.ardrone2.navdata import (
    NAVDATA_START,
    CtrlState,
    DroneState,
    FluState,
    TimeOption,
    demo_from_flu,
    encode_navdata,
)
from drivers.ardrone2.drone import Drone
from drivers.ardrone2.settings import DriverPorts


@dataclass
class Received:
    at: float  # perf_counter
    datagram: bytes
    commands: list[at.AtCommand]


@dataclass
class PeerState:
    bootstrap: bool = True
    command_ack: bool = False
    emergency: bool = False
    flying: bool = False
    com_watchdog: bool = False  # the drone's own "commands stopped" flag; a client answers with COMWDG
    last_ref_emergency_bit: bool = False
    configs: dict[str, str] = field(default_factory=dict)


class _Udp(asyncio.DatagramProtocol):
    def __init__(self, handler) -> None:
        self.handler = handler
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        self.handler(data, addr)


class FakeDrone:
    def __init__(self, navdata_hz: float = 50.0, video_bytes: bytes = b"", video_chunk: int = 1500) -> None:
        self.navdata_hz = navdata_hz
        self.video_bytes = video_bytes
        self.video_chunk = video_chunk
        self.state = PeerState()
        self.received: list[Received] = []
        self.navdata_paused = False
        self.sequence = 0
        self.client: tuple[str, int] | None = None
        self.first_navdata_at: float | None = None  # perf_counter when the first navdata packet went out
        self.config_dump = {"general:num_version_config": "1", "general:navdata_demo": "TRUE", "video:video_channel": "1"}
        self._tasks: list[asyncio.Task] = []
        self._control_writers: list[asyncio.StreamWriter] = []

    async def __aenter__(self) -> FakeDrone:
        loop = asyncio.get_running_loop()
        self._at_transport, _ = await loop.create_datagram_endpoint(lambda: _Udp(self._on_at), local_addr=("127.0.0.1", 0))
        self._nav_transport, _ = await loop.create_datagram_endpoint(lambda: _Udp(self._on_nav), local_addr=("127.0.0.1", 0))
        self._video_server = await asyncio.start_server(self._serve_video, "127.0.0.1", 0)
        self._control_server = await asyncio.start_server(self._serve_control, "127.0.0.1", 0)
        self._tasks.append(asyncio.create_task(self._navdata_loop()))
        return self

    async def __aexit__(self, *exc) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        for writer in self._control_writers:
            writer.close()
        self._at_transport.close()
        self._nav_transport.close()
        for server in (self._video_server, self._control_server):
            server.close()

    @property
    def ports(self) -> DriverPorts:
        return DriverPorts(
            at=self._at_transport.get_extra_info("sockname")[1],
            navdata=self._nav_transport.get_extra_info("sockname")[1],
            video=self._video_server.sockets[0].getsockname()[1],
            control=self._control_server.sockets[0].getsockname()[1],
        )

    def commands(self) -> list[tuple[float, at.AtCommand]]:
        return [(r.at, c) for r in self.received for c in r.commands]

    async def datagrams(self, first: int, upto: int, timeout_s: float = 5.0) -> list[at.AtCommand]:
        """The commands of the driver's datagrams number ``first`` .. ``upto - 1`` (its ``stats.datagrams_sent`` count).

        This peer is the only receiver and loopback UDP keeps the order, so its n-th datagram is the
        driver's n-th. Waits until they have all arrived (event-driven; ``timeout_s`` is only a deadline).
        """
        deadline = time.perf_counter() + timeout_s
        while len(self.received) < upto:
            assert time.perf_counter() < deadline, f"only {len(self.received)} of {upto} datagrams arrived"
            await asyncio.sleep(0.005)
        return [c for r in self.received[first:upto] for c in r.commands]

    # --- AT side: act on commands the way the drone does ---

    def _on_at(self, data: bytes, addr) -> None:
        commands = at.parse_at_datagram(data)
        self.received.append(Received(time.perf_counter(), data, commands))
        for command in commands:
            if isinstance(command, at.Config):
                self.state.configs[command.key] = command.value
                self.state.command_ack = True
                if command.key == "general:navdata_demo":
                    self.state.bootstrap = False
            elif isinstance(command, at.Ctrl):
                if command.mode == at.CTRL_MODE_ACK:
                    self.state.command_ack = False
                elif command.mode == at.CTRL_MODE_GET_CONFIG:
                    for writer in self._control_writers:
                        writer.write(format_config(self.config_dump))
            elif isinstance(command, at.Comwdg):
                self.state.com_watchdog = False
            elif isinstance(command, at.Ref):
                if command.emergency and not self.state.last_ref_emergency_bit:
                    self.state.emergency = not self.state.emergency
                    self.state.flying = False
                self.state.last_ref_emergency_bit = command.emergency
                if not self.state.emergency:
                    self.state.flying = command.takeoff

    # --- navdata side ---

    def _on_nav(self, data: bytes, addr) -> None:
        if data == NAVDATA_START:
            self.client = addr

    def state_word(self) -> int:
        bits = DroneState(0)
        if self.state.bootstrap:
            bits |= DroneState.NAVDATA_BOOTSTRAP
        else:
            bits |= DroneState.NAVDATA_DEMO
        if self.state.command_ack:
            bits |= DroneState.COMMAND_ACK
        if self.state.emergency:
            bits |= DroneState.EMERGENCY
        if self.state.flying:
            bits |= DroneState.FLYING
        if self.state.com_watchdog:
            bits |= DroneState.COM_WATCHDOG
        return int(bits)

    def packet(self) -> bytes:
        self.sequence += 1
        ctrl = CtrlState.FLYING if self.state.flying else CtrlState.LANDED
        options = [] if self.state.bootstrap else [
            demo_from_flu(FluState(0.01, -0.02, 0.5, 0.1, 0.0, 0.0, 1.0 if self.state.flying else 0.0), ctrl, 80),
            TimeOption(TimeOption.pack_time(time.monotonic() % 2048)),
        ]
        return encode_navdata(self.state_word(), self.sequence, options)

    async def _navdata_loop(self) -> None:
        period = 1.0 / self.navdata_hz
        while True:
            await asyncio.sleep(period)
            if self.client is not None and not self.navdata_paused:
                if self.first_navdata_at is None:
                    self.first_navdata_at = time.perf_counter()
                self._nav_transport.sendto(self.packet(), self.client)

    def send_raw_navdata(self, data: bytes) -> None:
        assert self.client is not None
        self._nav_transport.sendto(data, self.client)

    # --- TCP side ---

    async def _serve_video(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            for start in range(0, len(self.video_bytes), self.video_chunk):
                writer.write(self.video_bytes[start:start + self.video_chunk])
                await writer.drain()
                await asyncio.sleep(0.001)
            await asyncio.sleep(3600)
        except (ConnectionError, asyncio.CancelledError):
            pass
        finally:
            writer.close()

    async def _serve_control(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._control_writers.append(writer)
        try:
            await reader.read()
        finally:
            self._control_writers.remove(writer)


async def sent_by_the_call(drone: Drone, peer: FakeDrone, call: Callable[[], Awaitable[None]]) -> list[at.AtCommand]:
    """What ``await call()`` itself put on the wire before it returned, with no keep-alive tick in between.

    "Sent at once" as a property of the code rather than of the machine's speed: a command left to the
    next keep-alive tick is not among these, however fast or slow that tick comes.
    """
    before, ticks = drone.stats.datagrams_sent, drone.stats.keepalive_ticks
    await call()
    assert drone.stats.keepalive_ticks == ticks, "the call yielded to the keep-alive"
    return await peer.datagrams(before, drone.stats.datagrams_sent)
