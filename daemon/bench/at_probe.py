"""A UDP tap on the AT channel, in its own process: when did the emergency bit hit the wire?

The flight daemon sends its AT commands to the probe, which forwards each
datagram unchanged to the drone or simulator and reports the arrival time
of each one whose REF carries the emergency bit. The arrival time is the
kernel's receive timestamp (``SO_TIMESTAMPNS``), converted to the
system-wide monotonic clock the daemon uses, so neither the daemon's loop
nor the probe's own scheduling delays the measurement; running in a
separate process keeps it independent of the loop being measured.
"""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.connection
import re
import select
import socket
import struct
import time

EMERGENCY_BIT = 0x100
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # Linux
_REF = re.compile(rb"AT\*REF=(\d+),(-?\d+)")
START_TIMEOUT_S = 60.0


def _kernel_arrival(ancdata: list) -> float | None:
    """The kernel receive time of a datagram on the monotonic clock (None if the kernel gave none)."""
    for level, kind, data in ancdata:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(data) >= 16:
            seconds, nanoseconds = struct.unpack_from("qq", data)
            return seconds + nanoseconds * 1e-9 - (time.time() - time.monotonic())
    return None


def _probe_main(listen: socket.socket, forward_to: tuple[str, int], report: mp.connection.Connection, stop: mp.connection.Connection, refs: mp.connection.Connection | None, ready) -> None:  # noqa: ANN001 - an mp.Event
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listen.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    ready.set()
    try:
        while True:
            ready, _, _ = select.select([listen, stop], [], [], 0.5)
            if stop in ready:
                return
            if listen not in ready:
                continue
            data, ancdata, _flags, _addr = listen.recvmsg(65536, socket.CMSG_SPACE(16))
            arrived = _kernel_arrival(ancdata) or time.monotonic()
            out.sendto(data, forward_to)
            if refs is not None and _REF.search(data):
                refs.send(arrived)
            for match in _REF.finditer(data):
                if int(match.group(2)) & EMERGENCY_BIT:
                    report.send(arrived)
                    break
    except (EOFError, OSError, KeyboardInterrupt):
        return
    finally:
        out.close()


class AtProbe:
    """``with AtProbe(("127.0.0.1", sim_at_port)) as probe:`` then point the driver's AT port at ``probe.port``.

    ``every_ref=True`` also reports the arrival of every datagram carrying a REF (:meth:`ref_times`).
    """

    def __init__(self, forward_to: tuple[str, int], every_ref: bool = False) -> None:
        self.forward_to = forward_to
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._listen.bind(("127.0.0.1", 0))
        self.port: int = self._listen.getsockname()[1]
        context = mp.get_context("spawn")
        self._report_r, report_w = context.Pipe(duplex=False)
        stop_r, self._stop_w = context.Pipe(duplex=False)
        self._refs_r, refs_w = context.Pipe(duplex=False) if every_ref else (None, None)
        ready = context.Event()
        self._process = context.Process(target=_probe_main, args=(self._listen, forward_to, report_w, stop_r, refs_w, ready), name="helideck-at-probe", daemon=True)
        self._process.start()
        # Forwarding from the first datagram on: a driver's handshake must not wait out the child's start-up.
        if not ready.wait(START_TIMEOUT_S):
            self._process.kill()
            raise RuntimeError(f"the AT probe did not start within {START_TIMEOUT_S:g} s")
        report_w.close()
        stop_r.close()
        if refs_w is not None:
            refs_w.close()
        self._listen.close()  # the child owns it now

    def __enter__(self) -> "AtProbe":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def emergency_times(self) -> list[float]:
        """Arrival times of emergency-bit datagrams reported since the last call."""
        times = []
        while self._report_r.poll():
            times.append(self._report_r.recv())
        return times

    def ref_times(self) -> list[float]:
        """Arrival times of REF-carrying datagrams since the last call (``every_ref=True`` only)."""
        assert self._refs_r is not None, "AtProbe(..., every_ref=True)"
        times = []
        while self._refs_r.poll():
            times.append(self._refs_r.recv())
        return times

    def first_emergency_after(self, t0: float, timeout_s: float = 1.0) -> float | None:
        """Arrival time of the first emergency datagram at or after ``t0`` (blocking up to ``timeout_s``)."""
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            try:
                has_report = self._report_r.poll(max(0.0, remaining))
                arrived = self._report_r.recv() if has_report else None
            except (EOFError, OSError):
                return None  # the probe process is gone
            if arrived is not None:
                if arrived >= t0:
                    return arrived
            elif remaining <= 0:
                return None

    def close(self) -> None:
        try:
            self._stop_w.send(b"x")
        except OSError:
            pass
        self._process.join(2.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(1.0)
        self._stop_w.close()
        self._report_r.close()
        if self._refs_r is not None:
            self._refs_r.close()
