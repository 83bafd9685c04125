"""The typed asyncio API of one AR.Drone 2.0: ``async with Drone(settings) as drone: ...``.

Entering the context opens the four channels and runs the SDK's start
sequence (navdata bootstrap → multiconfig session → navdata mode → camera
→ the ``[driver.drone_config]`` control limits, each CONFIG confirmed by
the command-ack bit and cleared with ``AT*CTRL=5``). From then on a keep-alive coroutine resends REF and PCMD at
``keepalive_hz`` so the drone's 2 s watchdog never trips; commands that must
not wait for the next tick (take-off, land, emergency) go on the wire at
once. Navdata and decoded video are handed to every consumer through a small
bounded queue that drops the oldest item: a slow consumer sees the newest
data, never stalls the receiver. Silence on navdata for
``link_loss_timeout_s`` is reported as :class:`LinkLost`.

No REF goes out before the first valid navdata packet: until the driver
knows whether the drone is in the air, a REF either way could be wrong (a
REF without the take-off bit lands a flying drone, one with it takes off a
landed one). Meanwhile only COMWDG and the handshake's packets are sent.
The first packet's state is adopted: a drone already flying keeps REF's
take-off bit set until the caller asks it to land. After a link loss REF
pauses the same way (PCMD goes on) until navdata returns, so a drone that
rebooted on the ground is not taken off again by a held bit; an explicit
command (land, take-off, emergency) goes out at once regardless.

Emergency uses REF bit 8, which the drone treats as a toggle on its rising
edge: the driver holds the bit until navdata reports the EMERGENCY state,
then drops it. The driver remembers the bit of the last REF it put on the
wire; a new toggle (emergency or reset) that would follow a high bit first
sends one REF with the bit low in its own datagram, so the drone always sees
the edge and callers need no pause between confirmation and reset.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator, Callable
from dataclasses import asdict, dataclass, field
from typing import Generic, TypeVar

from drivers.ardrone2 import at
from drivers.ardrone2.control import read_config
from drivers.ardrone2.errors import DriverError, LinkError, NavdataError
from drivers.ardrone2.navdata import NAVDATA_START, CtrlState, DroneState, Navdata, parse_navdata
from drivers.ardrone2.pave import PaveFramer
from drivers.ardrone2.settings import DriverPorts, DriverSettings
from drivers.ardrone2.video import H264Decoder, ThreadedDecoder, VideoFrame, receive_pictures

log = logging.getLogger(__name__)
T = TypeVar("T")

_CLOSED = object()
_RECONNECT_S = 0.5
_REF_PREFIX = b"AT*REF="
# Control states in which the drone holds itself in the air (LANDING is not one: a landing is left to finish).
_AIRBORNE_CTRL_STATES = frozenset({CtrlState.TAKEOFF, CtrlState.FLYING, CtrlState.HOVERING, CtrlState.GOTOFIX, CtrlState.LOOPING})


def airborne(nav: Navdata) -> bool:
    """Is the drone in the air by this packet? The demo option's control state when known, else state bit 0."""
    if isinstance(nav.ctrl_state, CtrlState):
        return nav.ctrl_state in _AIRBORNE_CTRL_STATES
    return DroneState.FLYING in nav.state


@dataclass(frozen=True, slots=True)
class LinkLost:
    """No valid navdata for ``silent_for_s`` (≥ the configured timeout); ``at`` is the monotonic clock."""

    at: float
    silent_for_s: float


@dataclass(frozen=True, slots=True)
class LinkRestored:
    """Navdata flows again after a :class:`LinkLost`; ``outage_s`` since the last packet before the loss."""

    at: float
    outage_s: float


LinkEvent = LinkLost | LinkRestored


@dataclass(slots=True)
class DriverStats:
    """Counters for the console and the tests; plain ints so they can be read at any time."""

    navdata_ok: int = 0
    navdata_dropped: dict[str, int] = field(default_factory=dict)  # reason → count
    datagrams_sent: int = 0
    commands_sent: int = 0
    keepalive_ticks: int = 0
    send_errors: int = 0
    link_losses: int = 0
    configs_acked: int = 0
    video_connects: int = 0
    video_bytes: int = 0
    video_frames: int = 0  # complete PaVE frames
    video_decoded: int = 0
    video_decode_errors: int = 0
    video_skipped_before_key: int = 0
    video_garbage_bytes: int = 0

    def drop(self, reason: str) -> None:
        self.navdata_dropped[reason] = self.navdata_dropped.get(reason, 0) + 1

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


class _Fanout(Generic[T]):
    """One producer, many ``async for`` consumers, each with a bounded drop-oldest queue."""

    def __init__(self, maxsize: int) -> None:
        self._maxsize = maxsize
        self._queues: set[asyncio.Queue[object]] = set()
        self._closed = False

    @property
    def consumers(self) -> int:
        return len(self._queues)

    def publish(self, item: T) -> None:
        for queue in self._queues:
            if queue.full():
                queue.get_nowait()
            queue.put_nowait(item)

    def close(self) -> None:
        self._closed = True
        for queue in self._queues:
            if queue.full():
                queue.get_nowait()
            queue.put_nowait(_CLOSED)

    async def subscribe(self) -> AsyncIterator[T]:
        if self._closed:
            return
        queue: asyncio.Queue[object] = asyncio.Queue(self._maxsize)
        self._queues.add(queue)
        try:
            while True:
                item = await queue.get()
                if item is _CLOSED:
                    return
                yield item  # type: ignore[misc]
        finally:
            self._queues.discard(queue)


class _AtProtocol(asyncio.DatagramProtocol):
    def __init__(self, stats: DriverStats) -> None:
        self._stats = stats

    def error_received(self, exc: Exception) -> None:  # e.g. ICMP port unreachable while the drone boots
        self._stats.send_errors += 1


class _NavdataProtocol(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Callable[[bytes], None], stats: DriverStats) -> None:
        self._on_datagram = on_datagram
        self._stats = stats

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self._on_datagram(data)

    def error_received(self, exc: Exception) -> None:
        self._stats.drop("socket_error")


@dataclass(slots=True)
class _Waiter:
    predicate: Callable[[Navdata], bool]
    future: asyncio.Future[Navdata]


class Drone:
    """One AR.Drone 2.0 (or the simulator) reached over its four ports; use as an async context manager."""

    def __init__(self, settings: DriverSettings, host: str | None = None, ports: DriverPorts | None = None) -> None:
        self.settings = settings
        self.host = host if host is not None else settings.host
        self.ports = ports if ports is not None else settings.ports
        self.stats = DriverStats()
        self._encoder = at.AtEncoder()
        self._at: asyncio.DatagramTransport | None = None
        self._nav: asyncio.DatagramTransport | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._video_task: asyncio.Task[None] | None = None
        self._rehandshake: asyncio.Task[None] | None = None
        self._navdata_fanout: _Fanout[Navdata] = _Fanout(settings.navdata_queue)
        self._video_fanout: _Fanout[VideoFrame] = _Fanout(settings.video_queue)
        self._link_fanout: _Fanout[LinkEvent] = _Fanout(64)
        self._waiters: list[_Waiter] = []
        self._config_lock: asyncio.Lock | None = None
        self._latest: Navdata | None = None
        self._last_navdata_at: float | None = None
        self._last_sequence: int | None = None
        self._link_up = False
        self._handshake_done = False
        self._closed = False
        # what the keep-alive sends
        self._ref_live = False  # no REF until the first navdata (or an explicit command) says what it must be
        self._joined_airborne = False
        self._takeoff_bit = False
        self._emergency_toggle = False  # hold REF bit 8 until the EMERGENCY state flips
        self._emergency_target: bool | None = None
        self._ref_emergency_sent = False  # bit 8 of the last REF that went on the wire
        self._setpoint: tuple[float, float, float, float] | None = None  # FLU-normalised
        self._setpoint_at = 0.0
        self.framer = PaveFramer()
        self.decoder = H264Decoder()
        self._decode_thread = ThreadedDecoder(self.decoder)  # H.264 never runs on the event loop

    # --- lifecycle ---

    async def __aenter__(self) -> Drone:
        await self.connect()
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.close()

    async def connect(self) -> None:
        """Open the sockets, start the keep-alive and link monitor, run the handshake (LinkError on timeout)."""
        if self._closed or self._at is not None:
            raise DriverError("a Drone connects once; create a new one to reconnect")
        loop = asyncio.get_running_loop()
        self._config_lock = asyncio.Lock()
        try:
            self._at, _ = await loop.create_datagram_endpoint(lambda: _AtProtocol(self.stats), remote_addr=(self.host, self.ports.at))
            self._nav, _ = await loop.create_datagram_endpoint(
                lambda: _NavdataProtocol(self._on_navdata_datagram, self.stats), remote_addr=(self.host, self.ports.navdata)
            )
        except OSError as error:
            await self.close()
            raise LinkError(f"cannot open the drone's UDP ports at {self.host}: {error}") from None
        self._tasks = [
            asyncio.create_task(self._keepalive_loop(), name="ardrone2-keepalive"),
            asyncio.create_task(self._link_monitor_loop(), name="ardrone2-link-monitor"),
        ]
        try:
            await self._handshake()
        except BaseException:
            await self.close()
            raise

    async def close(self) -> None:
        """Stop every coroutine, close the sockets and end every consumer's ``async for``. Idempotent."""
        if self._closed:
            return
        self._closed = True
        tasks = [t for t in (*self._tasks, self._video_task, self._rehandshake) if t is not None]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        await self._decode_thread.close()
        for transport in (self._at, self._nav):
            if transport is not None:
                transport.close()
        for waiter in self._waiters:
            if not waiter.future.done():
                waiter.future.set_exception(LinkError("drone connection closed"))
        self._waiters.clear()
        self._navdata_fanout.close()
        self._video_fanout.close()
        self._link_fanout.close()

    # --- streams ---

    async def navdata(self) -> AsyncIterator[Navdata]:
        """Every valid navdata packet from now on (bad ones are counted in ``stats`` and dropped)."""
        async for nav in self._navdata_fanout.subscribe():
            yield nav

    async def video(self) -> AsyncIterator[VideoFrame]:
        """Decoded frames; the video connection opens on the first call and reconnects on its own."""
        if self._video_task is None and not self._closed:
            self._video_task = asyncio.create_task(self._video_loop(), name="ardrone2-video")
        async for frame in self._video_fanout.subscribe():
            yield frame

    async def link_events(self) -> AsyncIterator[LinkEvent]:
        async for event in self._link_fanout.subscribe():
            yield event

    @property
    def latest(self) -> Navdata | None:
        """The newest valid navdata packet (None before the first)."""
        return self._latest

    @property
    def link_up(self) -> bool:
        return self._link_up

    @property
    def joined_airborne(self) -> bool:
        """The drone was already flying when this driver connected (REF then holds the take-off bit)."""
        return self._joined_airborne

    # --- commands ---

    async def takeoff(self) -> None:
        """Set REF's take-off bit (held by the keep-alive) and send it now; refused while in emergency."""
        if self._latest is not None and DroneState.EMERGENCY in self._latest.state:
            raise DriverError("drone is in emergency state; reset_emergency() before take-off")
        self._setpoint = None
        self._takeoff_bit = True
        self._ref_live = True
        self._send([self._encoder.ref(takeoff=True, emergency=self._emergency_toggle), self._encoder.pcmd(0, 0, 0, 0, hover=True)])

    async def land(self) -> None:
        """Clear the take-off bit and send it now (the drone lands from any flying state)."""
        self._setpoint = None
        self._takeoff_bit = False
        self._ref_live = True
        # a held emergency bit stays held: dropping it here would let the next keep-alive toggle a second time
        self._send([self._encoder.ref(takeoff=False, emergency=self._emergency_toggle), self._encoder.pcmd(0, 0, 0, 0, hover=True)])

    async def emergency(self) -> None:
        """Cut the motors: REF bit 8 goes on the wire before this returns and is held until navdata confirms."""
        self._setpoint = None
        self._takeoff_bit = False
        self._ref_live = True
        already = self._latest is not None and DroneState.EMERGENCY in self._latest.state and self._link_up
        if not already:
            self._begin_toggle(True)
        self._send([self._encoder.ref(emergency=self._emergency_toggle), self._encoder.pcmd(0, 0, 0, 0, hover=True)])

    async def reset_emergency(self) -> None:
        """Leave the emergency state (motors stay off; take-off is allowed again)."""
        if self._latest is None or DroneState.EMERGENCY not in self._latest.state:
            return
        self._takeoff_bit = False
        self._begin_toggle(False)
        self._send([self._encoder.ref(emergency=True)])

    def _begin_toggle(self, target: bool) -> None:
        """Hold REF bit 8 until the EMERGENCY state reads ``target``, making sure the drone sees a rising edge."""
        if not self._emergency_toggle and self._ref_emergency_sent:
            self._send([self._encoder.ref(takeoff=self._takeoff_bit, emergency=False)])  # its own datagram: the low half
        self._emergency_toggle = True
        self._emergency_target = target

    def move(self, roll: float, pitch: float, gaz: float, yaw: float) -> None:
        """FLU-normalised set-point in [-1, 1] (fractions of the configured maxima), sent by the keep-alive.

        +roll moves right, +pitch forward, +gaz up, +yaw counter-clockwise.
        Out-of-range or non-finite values raise :class:`AtArgumentError`. A
        set-point not renewed within ``command_timeout_s`` decays to hover.
        """
        values = tuple(at.check_unit_range(n, v) for n, v in zip(("roll", "pitch", "gaz", "yaw"), (roll, pitch, gaz, yaw)))
        self._setpoint = values  # type: ignore[assignment]
        self._setpoint_at = asyncio.get_running_loop().time()

    def hover(self) -> None:
        """PCMD flag 0: the drone holds position with its own optical flow."""
        self._setpoint = None

    async def flat_trim(self) -> None:
        """FTRIM: tell a landed drone it stands level."""
        self._send([self._encoder.ftrim()])

    async def calibrate_magnetometer(self) -> None:
        """CALIB (device 0): the flying drone turns on itself to calibrate its compass."""
        self._send([self._encoder.calib(0)])

    async def set_config(self, key: str, value: str) -> None:
        """CONFIG_IDS + CONFIG, wait for the command-ack bit, then CTRL=5 until it clears (LinkError on timeout)."""
        assert self._config_lock is not None, "connect() first"
        settings = self.settings
        async with self._config_lock:
            ack = DroneState.COMMAND_ACK
            if self._latest is not None and ack in self._latest.state:
                await self._wait(lambda nav: ack not in nav.state, settings.ack_timeout_s, lambda: self._send([self._encoder.ctrl(at.CTRL_MODE_ACK)]), "stale command-ack to clear")
            await self._wait(
                lambda nav: ack in nav.state,
                settings.ack_timeout_s,
                lambda: self._send([
                    self._encoder.config_ids(settings.session_id, settings.user_id, settings.application_id),
                    self._encoder.config(key, value),
                ]),
                f"command-ack for {key}={value}",
            )
            await self._wait(lambda nav: ack not in nav.state, settings.ack_timeout_s, lambda: self._send([self._encoder.ctrl(at.CTRL_MODE_ACK)]), f"command-ack of {key} to clear")
            self.stats.configs_acked += 1

    async def read_config(self) -> dict[str, str]:
        """The drone's whole configuration from the control channel (TCP 5559)."""
        return await read_config(
            self.host,
            self.ports.control,
            lambda: self._send([self._encoder.ctrl(at.CTRL_MODE_GET_CONFIG, 0)]),
            self.settings.control_timeout_s,
            retry_s=self.settings.handshake_retry_s,
        )

    async def wait_for(self, predicate: Callable[[Navdata], bool], timeout_s: float) -> Navdata:
        """The first navdata (the latest one included) satisfying ``predicate``; LinkError after ``timeout_s``."""
        if self._latest is not None and predicate(self._latest):
            return self._latest
        return await self._wait(predicate, timeout_s, None, "navdata condition")

    # --- internals ---

    def _send(self, commands: list[bytes]) -> None:
        if self._at is None or self._at.is_closing():
            raise LinkError("drone connection is not open")
        for datagram in at.batch(commands):
            self._at.sendto(datagram)
            self.stats.datagrams_sent += 1
        self.stats.commands_sent += len(commands)
        for command in commands:
            if command.startswith(_REF_PREFIX):
                self._ref_emergency_sent = bool(int(command[command.rindex(b",") + 1:-1]) & at.REF_EMERGENCY)

    def _keepalive_commands(self) -> list[bytes]:
        if not self._ref_live and not self._handshake_done:
            return [self._encoder.comwdg()]  # connecting: feed the watchdog without touching the flight state
        loop = asyncio.get_running_loop()
        if self._ref_live:
            commands = [self._encoder.ref(takeoff=self._takeoff_bit, emergency=self._emergency_toggle)]
        else:  # link lost: no REF until navdata says what the drone does now (it may have rebooted on the ground)
            commands = [self._encoder.comwdg()]
        setpoint = self._setpoint
        if setpoint is not None and loop.time() - self._setpoint_at > self.settings.command_timeout_s:
            setpoint = self._setpoint = None
        if setpoint is None:
            commands.append(self._encoder.pcmd(0, 0, 0, 0, hover=True))
        else:
            commands.append(self._encoder.pcmd(*at.pcmd_from_flu(*setpoint)))
        if self._latest is not None and DroneState.COM_WATCHDOG in self._latest.state:
            commands.append(self._encoder.comwdg())
        return commands

    async def _keepalive_loop(self) -> None:
        """Absolute-time ticks, so the average rate stays at keepalive_hz.

        A tick delayed by a busy loop is sent as soon as possible (catching up
        at most one period); after a longer stall the schedule restarts from
        now rather than firing a burst of stale commands.
        """
        loop = asyncio.get_running_loop()
        period = 1.0 / self.settings.keepalive_hz
        next_tick = loop.time()
        while True:
            try:
                self._send(self._keepalive_commands())
                self.stats.keepalive_ticks += 1
            except (LinkError, OSError):
                self.stats.send_errors += 1
            next_tick += period
            now = loop.time()
            if next_tick < now - period:
                next_tick = now
            await asyncio.sleep(max(0.0, next_tick - now))

    async def _link_monitor_loop(self) -> None:
        loop = asyncio.get_running_loop()
        timeout = self.settings.link_loss_timeout_s
        check = min(timeout / 5.0, 0.05)
        last_start = -1e9
        while True:
            await asyncio.sleep(check)
            now = loop.time()
            if self._link_up and self._last_navdata_at is not None and now - self._last_navdata_at > timeout:
                self._link_up = False
                self._last_sequence = None  # the drone may restart its count
                if not self._emergency_toggle:  # a held emergency bit stays on the wire regardless
                    self._ref_live = False  # re-adopt the drone's state from the next navdata
                self.stats.link_losses += 1
                self._link_fanout.publish(LinkLost(now, now - self._last_navdata_at))
            if not self._link_up and self._handshake_done and now - last_start >= self.settings.handshake_retry_s:
                self._send_navdata_start()
                last_start = now

    def _send_navdata_start(self) -> None:
        if self._nav is not None and not self._nav.is_closing():
            self._nav.sendto(NAVDATA_START)

    def _on_navdata_datagram(self, data: bytes) -> None:
        now = asyncio.get_running_loop().time()
        try:
            nav = parse_navdata(data, now)
        except NavdataError as error:
            self.stats.drop(error.reason)
            return
        if self._last_sequence is not None and nav.sequence <= self._last_sequence:
            self.stats.drop("stale")
            return
        self._last_sequence = nav.sequence
        previous_at = self._last_navdata_at
        self._latest = nav
        self._last_navdata_at = now
        self.stats.navdata_ok += 1
        if not self._ref_live:
            self._adopt(nav)
        if not self._link_up:
            self._link_up = True
            if previous_at is not None and self.stats.link_losses:
                self._link_fanout.publish(LinkRestored(now, now - previous_at))
        if self._emergency_target is not None and (DroneState.EMERGENCY in nav.state) == self._emergency_target:
            self._emergency_toggle = False
            self._emergency_target = None
        if self._handshake_done and DroneState.NAVDATA_BOOTSTRAP in nav.state and self._rehandshake is None:
            # the drone restarted its navdata server (reboot, Wi-Fi drop): adopt its state afresh (a rebooted
            # drone is on the ground and must not take off again on a held bit), then configure it again
            self._adopt(nav)
            self._rehandshake = asyncio.create_task(self._redo_handshake(), name="ardrone2-rehandshake")
        for waiter in list(self._waiters):
            if not waiter.future.done() and waiter.predicate(nav):
                waiter.future.set_result(nav)
        self._navdata_fanout.publish(nav)

    def _adopt(self, nav: Navdata) -> None:
        """First navdata (again after a loss): REF follows the drone's own state, so joining a flying drone does not land it."""
        flying = airborne(nav) and DroneState.EMERGENCY not in nav.state
        if not self._handshake_done:
            self._joined_airborne = flying
        self._takeoff_bit = flying
        self._ref_live = True
        if flying:
            log.info("navdata says the drone is in the air: holding REF's take-off bit")

    async def _wait(self, predicate: Callable[[Navdata], bool], timeout_s: float, resend: Callable[[], None] | None, what: str) -> Navdata:
        """Wait for a navdata matching ``predicate``, calling ``resend`` now and every retry interval."""
        loop = asyncio.get_running_loop()
        waiter = _Waiter(predicate, loop.create_future())
        self._waiters.append(waiter)
        deadline = loop.time() + timeout_s
        try:
            while True:
                if resend is not None:
                    resend()
                remaining = deadline - loop.time()
                if remaining <= 0:
                    raise LinkError(f"timed out after {timeout_s} s waiting for {what} from {self.host}")
                try:
                    async with asyncio.timeout(min(remaining, self.settings.handshake_retry_s)):
                        return await asyncio.shield(waiter.future)
                except TimeoutError:
                    continue
        finally:
            with contextlib.suppress(ValueError):
                self._waiters.remove(waiter)
            if not waiter.future.done():
                waiter.future.cancel()

    async def _handshake(self) -> None:
        """bootstrap → session ids → navdata mode → camera within handshake_timeout_s, then the control limits.

        The limits come after the timed part, each CONFIG with its own
        ``ack_timeout_s``: four more round trips at 15 Hz navdata must not
        turn a slow but healthy link into a failed connect.
        """
        settings = self.settings
        try:
            async with asyncio.timeout(settings.handshake_timeout_s):
                await self._wait(lambda nav: True, settings.handshake_timeout_s, self._send_navdata_start, "the first navdata packet")
                await self._configure()
        except TimeoutError:
            raise LinkError(f"handshake with {self.host} did not finish within {settings.handshake_timeout_s} s") from None
        await self._apply_drone_config()
        self._handshake_done = True

    async def _configure(self) -> None:
        settings = self.settings
        await self.set_config("custom:session_id", settings.session_id)
        await self.set_config("custom:profile_id", settings.user_id)
        await self.set_config("custom:application_id", settings.application_id)
        await self.set_config("general:navdata_demo", "TRUE" if settings.navdata_demo else "FALSE")
        await self.wait_for(lambda nav: DroneState.NAVDATA_BOOTSTRAP not in nav.state, settings.ack_timeout_s)
        await self.set_config("video:video_channel", str(settings.video_channel))

    async def _apply_drone_config(self) -> None:
        if self.settings.drone_config.apply:
            for key, value in self.settings.drone_config.at_values().items():
                await self.set_config(key, value)

    async def _redo_handshake(self) -> None:
        try:
            await self._configure()
            await self._apply_drone_config()  # a restarted drone is back at its factory limits
        except LinkError as error:
            log.warning("re-configuring the drone after a navdata restart failed: %s", error)
        finally:
            self._rehandshake = None

    async def _video_loop(self) -> None:
        while True:
            try:
                reader, writer = await asyncio.open_connection(self.host, self.ports.video)
            except OSError:
                await asyncio.sleep(_RECONNECT_S)
                continue
            self.stats.video_connects += 1
            self.framer.reset()
            await self._decode_thread.reset()
            try:
                async with contextlib.aclosing(receive_pictures(reader, self.framer, self._decode_thread, self._on_video_chunk)) as pictures:
                    async for picture in pictures:
                        self._video_fanout.publish(picture)
            except OSError:
                pass
            finally:
                writer.close()
                with contextlib.suppress(OSError, TimeoutError):
                    async with asyncio.timeout(1.0):
                        await writer.wait_closed()
            await asyncio.sleep(_RECONNECT_S)

    def _on_video_chunk(self, size: int) -> None:
        self.stats.video_bytes += size
        self._update_video_stats()

    def _update_video_stats(self) -> None:
        self.stats.video_frames = self.framer.stats.frames
        self.stats.video_garbage_bytes = self.framer.stats.garbage_bytes
        self.stats.video_decoded = self.decoder.stats.decoded
        self.stats.video_decode_errors = self.decoder.stats.errors
        self.stats.video_skipped_before_key = self.decoder.stats.skipped_before_key
