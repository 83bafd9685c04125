"""The simulator on the wire: the AR.Drone 2.0's four ports (and a ground-truth port) on loopback.

- UDP ``at`` (5556): AT commands in, parsed by the driver's own
  :func:`drivers.ardrone2.at.parse_at_datagram` and applied by :class:`Simulation`.
- UDP ``navdata`` (5554): any datagram (the SDK's ``01 00 00 00``) registers
  its sender, which is answered at once and then streamed navdata (demo
  15 Hz / full 200 Hz, per ``general:navdata_demo``) from this port.
- TCP ``video`` (5555): PaVE-framed H.264 of the camera selected by
  ``video:video_channel``, 30 fps, IDR every second, ~100 ms after capture.
  New clients join mid-stream (decode from the first IDR, as with the drone).
- TCP ``control`` (5559): the configuration file, sent after ``AT*CTRL=<seq>,4,0``.
- TCP ``truth`` (5560): ground truth as JSON lines (see ``truth.py``);
  not part of the drone's protocol, for evaluation and the sim overlay only.

Two clocks (see README, "Simulator"):

- *realtime*: physics ticks follow the wall clock; rendering and encoding
  run in a worker thread (OpenCV and x264 release the GIL) from a snapshot
  of the state, so a frame never delays navdata.
- *fast* (lock-step): simulated time advances only when an AT datagram
  arrives — exactly ``round(fast_tick_s / physics_dt_s)`` physics ticks per
  datagram, after applying its commands — and everything due in those ticks
  (navdata, video frames whose latency has elapsed, truth lines, the
  configuration file) is sent before the next datagram is read. A client
  that drives it as fast as it can runs many times faster than real time,
  and the same seed, scenario and datagrams give byte-identical output.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import socket
from dataclasses import dataclass
from pathlib import Path

from drivers.ardrone2.pave import FrameType, PaveHeader
from drivers.simulator.scenario import Scenario
from drivers.simulator.settings import SimPorts
from drivers.simulator.simulation import FrameRequest, Simulation, TickDue
from drivers.simulator.video import PaveEncoder

log = logging.getLogger(__name__)

_SLOW_CLIENT_BYTES = 512 * 1024  # a TCP client this far behind skips video frames until the next IDR
_MAX_NAVDATA_CLIENTS = 4


@dataclass(frozen=True, slots=True)
class BoundPorts:
    at: int
    navdata: int
    video: int
    control: int
    truth: int

    def as_dict(self) -> dict[str, int]:
        return {"at": self.at, "navdata": self.navdata, "video": self.video, "control": self.control, "truth": self.truth}


class _AtProtocol(asyncio.DatagramProtocol):
    def __init__(self, server: "SimServer") -> None:
        self.server = server

    def datagram_received(self, data: bytes, addr: tuple) -> None:
        self.server._on_at(data)


class _NavdataProtocol(asyncio.DatagramProtocol):
    def __init__(self, server: "SimServer") -> None:
        self.server = server

    def datagram_received(self, data: bytes, addr: tuple) -> None:
        self.server._on_navdata_hello(addr)

    def error_received(self, exc: Exception) -> None:  # e.g. ICMP port unreachable from a client that left
        log.debug("navdata send failed: %s", exc)


class _TcpClients:
    """Connected clients of one TCP port; writes never block the simulator."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.writers: set[asyncio.StreamWriter] = set()
        self.waiting_for_idr: set[asyncio.StreamWriter] = set()

    async def handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.writers.add(writer)
        try:
            while await reader.read(4096):  # the drone ignores what clients send on these ports
                pass
        except (ConnectionError, OSError):
            pass
        except asyncio.CancelledError:
            pass  # server shutting down: end quietly (asyncio would log a cancelled handler as an error)
        finally:
            self.writers.discard(writer)
            self.waiting_for_idr.discard(writer)
            writer.close()

    def send(self, data: bytes, *, drop_when_slow: bool = False, idr: bool | None = None) -> None:
        """Write to every client. ``drop_when_slow``: skip clients too far behind — for video (``idr`` given)
        until the next IDR, since P-frames without their reference are useless; otherwise just this message."""
        for writer in list(self.writers):
            if writer.is_closing():
                self.writers.discard(writer)
                continue
            if drop_when_slow:
                slow = writer.transport.get_write_buffer_size() > _SLOW_CLIENT_BYTES
                if idr is None:
                    if slow:
                        continue
                else:
                    if slow:
                        self.waiting_for_idr.add(writer)
                    if writer in self.waiting_for_idr:
                        if not idr or slow:
                            continue
                        self.waiting_for_idr.discard(writer)
            writer.write(data)

    async def drain(self) -> None:
        for writer in list(self.writers):
            try:
                await writer.drain()
            except (ConnectionError, OSError):
                self.writers.discard(writer)

    def close(self) -> None:
        for writer in list(self.writers):
            writer.close()
        self.writers.clear()


class SimServer:
    """Serve one :class:`Simulation` on loopback. ``async with SimServer(...) as server:`` or start()/close()."""

    def __init__(
        self,
        settings,
        scenario: Scenario | str | Path | None = None,
        seed: int | None = None,
        *,
        fast: bool = False,
        ports: SimPorts | None = None,
    ) -> None:
        self.settings = settings
        self.config = settings.sim
        self.sim = Simulation(settings, scenario, seed)
        self.fast = fast
        self.wanted_ports = ports or self.config.ports
        self.host = self.config.host
        self.ports: BoundPorts | None = None
        self.navdata_clients: list[tuple] = []
        self.video = _TcpClients("video")
        self.control = _TcpClients("control")
        self.truth = _TcpClients("truth")
        self._transports: list[asyncio.BaseTransport] = []
        self._servers: list[asyncio.base_events.Server] = []
        self._tasks: list[asyncio.Task] = []
        self._navdata_transport: asyncio.DatagramTransport | None = None
        self._at_queue: asyncio.Queue[bytes] = asyncio.Queue()
        self._frames: asyncio.Queue[tuple[FrameRequest, float]] = asyncio.Queue(maxsize=3)
        self._pending_video: list[tuple[float, bytes, bool]] = []  # fast mode: (due sim time, PaVE bytes, idr)
        self._encoder: PaveEncoder | None = None
        self.latency_s = self.config.video.latency_ms / 1000.0
        self.ticks_per_datagram = max(1, round(self.config.fast_tick_s / self.sim.dt))
        self.datagrams = 0  # AT datagrams received
        self.processed = 0  # fast mode: AT datagrams whose ticks have run and whose output is sent
        self._last_navdata: bytes | None = None
        self._last_warning_s = -math.inf

    # ------------------------------------------------------------------ lifecycle

    async def __aenter__(self) -> "SimServer":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> BoundPorts:
        loop = asyncio.get_running_loop()
        await asyncio.to_thread(lambda: self.sim.scene)  # build the textures (~1 s) before the first frame is due
        p = self.wanted_ports
        at_transport, _ = await loop.create_datagram_endpoint(lambda: _AtProtocol(self), local_addr=(self.host, p.at))
        with contextlib.suppress(OSError):  # room for a fast-mode client that runs ahead (the kernel may cap it)
            at_transport.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        nav_transport, _ = await loop.create_datagram_endpoint(lambda: _NavdataProtocol(self), local_addr=(self.host, p.navdata))
        self._navdata_transport = nav_transport
        self._transports += [at_transport, nav_transport]
        bound = {}
        for name, clients, port in (("video", self.video, p.video), ("control", self.control, p.control), ("truth", self.truth, p.truth)):
            server = await asyncio.start_server(clients.handle, self.host, port)
            self._servers.append(server)
            bound[name] = server.sockets[0].getsockname()[1]
        self.ports = BoundPorts(
            at=at_transport.get_extra_info("sockname")[1],
            navdata=nav_transport.get_extra_info("sockname")[1],
            video=bound["video"],
            control=bound["control"],
            truth=bound["truth"],
        )
        if self.fast:
            self._tasks.append(asyncio.create_task(self._fast_loop(), name="sim-fast"))
        else:
            self._tasks.append(asyncio.create_task(self._realtime_loop(), name="sim-physics"))
            self._tasks.append(asyncio.create_task(self._video_worker(), name="sim-video"))
        return self.ports

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        self._tasks.clear()
        for clients in (self.video, self.control, self.truth):
            clients.close()
        for server in self._servers:
            server.close()
            with contextlib.suppress(Exception):
                await server.wait_closed()
        self._servers.clear()
        for transport in self._transports:
            transport.close()
        self._transports.clear()
        if self._encoder is not None:
            self._encoder.close()
            self._encoder = None

    async def run(self, duration_s: float | None = None) -> None:
        """Serve until cancelled, or until ``duration_s`` of simulated time has passed."""
        while duration_s is None or self.sim.time_s < duration_s:
            await asyncio.sleep(0.05)
            for task in self._tasks:
                if task.done() and task.exception() is not None:
                    raise task.exception()  # type: ignore[misc]

    # ------------------------------------------------------------------ inputs

    def _on_at(self, data: bytes) -> None:
        self.datagrams += 1
        if self.sim.lose_at_datagram():
            return
        if self.fast:
            self._at_queue.put_nowait(data)
            return
        self._apply(data)
        self._send_config_if_asked()

    def _apply(self, data: bytes) -> None:
        """Apply a datagram; say (at most once a second) what was ignored, as the drone silently would."""
        stats = self.sim.stats
        ignored = stats.malformed + stats.bad_config
        self.sim.apply_datagram(data)
        if stats.malformed + stats.bad_config > ignored:
            now = self.sim.time_s
            if now - self._last_warning_s >= 1.0:
                self._last_warning_s = now
                log.warning("ignored AT input (%d so far): %s", stats.malformed + stats.bad_config, stats.last_bad)

    def _on_navdata_hello(self, addr: tuple) -> None:
        if addr not in self.navdata_clients:
            self.navdata_clients.append(addr)
            # The drone serves one client; we keep the few latest so a reconnecting driver is never starved.
            del self.navdata_clients[:-_MAX_NAVDATA_CLIENTS]
        # The drone answers at once; repeating the current packet keeps fast mode's numbering independent of it.
        if self._navdata_transport is not None and not self.sim.navdata_lost:
            self._navdata_transport.sendto(self._last_navdata or self.sim.navdata_packet(), addr)

    def _send_config_if_asked(self) -> None:
        if self.sim.take_config_request():
            self.control.send(self.sim.config_text().encode("ascii"))

    # ------------------------------------------------------------------ outputs

    def _emit_common(self, due: TickDue) -> None:
        sim = self.sim
        if due.navdata:
            packet = sim.navdata_packet()  # built whether or not anyone listens: numbering never depends on clients
            self._last_navdata = packet
            if not sim.navdata_lost and not sim.lose_navdata_packet() and self._navdata_transport is not None:
                for addr in self.navdata_clients:
                    self._navdata_transport.sendto(packet, addr)
        if due.truth and self.truth.writers:
            self.truth.send((sim.truth.to_json() + "\n").encode("ascii"), drop_when_slow=not self.fast)

    def _encoder_for_stream(self) -> PaveEncoder:
        if self._encoder is None:
            v = self.config.video
            camera = self.sim.camera
            idr_every = max(1, round(v.fps * v.idr_interval_s))
            self._encoder = PaveEncoder(camera.width, camera.height, v.fps, idr_every, v.crf, v.preset)
        return self._encoder

    def _encode(self, request: FrameRequest) -> list[bytes]:
        image = self.sim.render(request)
        return self._encoder_for_stream().encode(image, request.index, int(round(request.time_s * 1000)))

    @staticmethod
    def _is_idr(packet: bytes) -> bool:
        return PaveHeader.unpack(packet[:64]).frame_type == FrameType.IDR

    # ------------------------------------------------------------------ realtime

    async def _realtime_loop(self) -> None:
        loop = asyncio.get_running_loop()
        dt = self.sim.dt
        start = loop.time()
        done = 0
        while True:
            target = int((loop.time() - start) / dt)
            if target - done > int(1.0 / dt):  # over a second behind (machine overloaded): slow time, do not spiral
                start = loop.time() - done * dt
                target = done + 1
            while done < target:
                due = self.sim.tick()
                done += 1
                self._emit_common(due)
                if due.frame and self.video.writers and not self._frames.full():
                    self._frames.put_nowait((self.sim.capture(), loop.time()))
            self._send_config_if_asked()
            await asyncio.sleep(max(0.0, start + (done + 1) * dt - loop.time()))

    async def _video_worker(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            request, captured_at = await self._frames.get()
            packets = await asyncio.to_thread(self._encode, request)
            delay = captured_at + self.latency_s - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            if self.sim.video_lost:
                continue
            for packet in packets:
                self.video.send(packet, drop_when_slow=True, idr=self._is_idr(packet))

    # ------------------------------------------------------------------ fast (lock-step)

    async def _fast_loop(self) -> None:
        sim = self.sim
        while True:
            data = await self._at_queue.get()
            self._apply(data)
            self._send_config_if_asked()
            for _ in range(self.ticks_per_datagram):
                due = sim.tick()
                self._emit_common(due)
                if due.frame and self.video.writers:
                    request = sim.capture()
                    for packet in self._encode(request):
                        self._pending_video.append((request.time_s + self.latency_s, packet, self._is_idr(packet)))
                while self._pending_video and self._pending_video[0][0] <= sim.time_s + 1e-9:
                    _, packet, idr = self._pending_video.pop(0)
                    if not sim.video_lost:
                        self.video.send(packet)
            # Lock-step: the next datagram waits until every TCP client has taken what this one produced.
            await self.video.drain()
            await self.truth.drain()
            await self.control.drain()
            self.processed += 1
