"""Run the real flight daemon against the real simulator (a child process on free ports) for a test."""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import subprocess
import time
from collections.abc import AsyncIterator, Callable, Iterator
from pathlib import Path

from daemon.runtime import FlightDaemon, LinkTarget
from daemon.sim_process import SimulatorProcess
from drivers.ardrone2.settings import DriverPorts


class TruthLog:
    """The test's own reader of the simulator's ground-truth port (the daemon never feeds truth to estimators)."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.lines: list[dict] = []
        self._task: asyncio.Task | None = None

    async def __aenter__(self) -> "TruthLog":
        reader, self._writer = await asyncio.open_connection("127.0.0.1", self.port)

        async def read() -> None:
            while line := await reader.readline():
                with contextlib.suppress(ValueError):
                    self.lines.append(json.loads(line))

        self._task = asyncio.create_task(read())
        return self

    async def __aexit__(self, *exc: object) -> None:
        self._task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await self._task
        self._writer.close()

    @property
    def latest(self) -> dict | None:
        return self.lines[-1] if self.lines else None

    def between(self, start_s: float, end_s: float) -> list[dict]:
        return [line for line in self.lines if start_s <= line["time_s"] < end_s]


async def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str, poll_s: float = 0.05) -> float:
    """Poll until ``predicate()``; returns the time it took, fails the test naming ``what``."""
    start = time.monotonic()
    while not predicate():
        if time.monotonic() - start > timeout_s:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        await asyncio.sleep(poll_s)
    return time.monotonic() - start


@contextlib.asynccontextmanager
async def flight(settings, scenario_toml: str, tmp_path: Path, *, seed: int = 1, ports_override: Callable | None = None, cutter: LinkCutter | None = None, **daemon_kwargs) -> AsyncIterator[tuple[FlightDaemon, SimulatorProcess, TruthLog]]:  # noqa: ANN001
    """Simulator with ``scenario_toml`` + daemon + a truth reader.

    ``ports_override(ports)`` may reroute the driver; ``cutter=LinkCutter`` (filled in here) relays
    navdata and video so the test can cut them.
    """
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(scenario_toml)
    daemon_kwargs.setdefault("gamepad", False)
    daemon_kwargs.setdefault("record", False)
    async with SimulatorProcess(None, scenario=str(scenario), seed=seed) as sim, contextlib.AsyncExitStack() as stack:
        ports = ports_override(sim.ports) if ports_override else sim.ports
        if cutter is not None:
            cutter.sim_ports = ports
            ports = await cutter.start()
            stack.push_async_callback(cutter.close)
        async with TruthLog(sim.truth_port) as truth:
            async with FlightDaemon(settings, LinkTarget("127.0.0.1", ports, simulated=True, truth_port=sim.truth_port), **daemon_kwargs) as daemon:
                try:
                    yield daemon, sim, truth
                except BaseException:
                    # What the flight logic decided, for the failure report.
                    for tr in daemon.transition_log():
                        print(f"{tr.t:10.2f} {tr.kind:8} {tr.source} -> {tr.target}: {tr.reason}")
                    if truth.latest:
                        print("truth at the end:", truth.latest["ctrl_state"], truth.latest["body_position_l"])
                    snap = daemon.snapshot()
                    print("rates:", snap.rates.model_dump(), "worker:", snap.vision_worker.model_dump(), "last vision note:", getattr(daemon.vision.last_result, "note", None), "driver:", daemon.drone.stats.as_dict())
                    raise


class LinkCutter:
    """The test's own relay between the driver and the simulator's navdata (UDP) and video (TCP) ports.

    It forwards every byte until the test cuts a stream (``cut_navdata()``, ``cut_video()``): the fault
    comes when the test asks for it, at the moment it has checked the flight is where it must be, not at
    a simulated time fixed in a scenario that a loaded machine may reach before the daemon is ready.
    """

    def __init__(self) -> None:
        self.sim_ports: DriverPorts | None = None  # set by flight()
        self.navdata_cut = False
        self.video_cut = False
        self._tasks: list[asyncio.Task] = []

    def cut_navdata(self) -> None:
        self.navdata_cut = True

    def cut_video(self) -> None:
        self.video_cut = True

    async def start(self) -> DriverPorts:
        """Listen on free loopback ports; returns the ports the driver must use instead of the simulator's."""
        loop = asyncio.get_running_loop()
        cutter = self
        driver_addr: list = []

        class FromSim(asyncio.DatagramProtocol):
            def datagram_received(self, data: bytes, addr) -> None:  # noqa: ANN001
                if driver_addr and not cutter.navdata_cut:
                    front.sendto(data, driver_addr[0])

        class FromDriver(asyncio.DatagramProtocol):
            def datagram_received(self, data: bytes, addr) -> None:  # noqa: ANN001
                driver_addr[:] = [addr]
                back.sendto(data)

        self._back, _ = await loop.create_datagram_endpoint(FromSim, remote_addr=("127.0.0.1", self.sim_ports.navdata))
        self._front, _ = await loop.create_datagram_endpoint(FromDriver, local_addr=("127.0.0.1", 0))
        back, front = self._back, self._front
        self._video = await asyncio.start_server(self._relay_video, "127.0.0.1", 0)
        return self.sim_ports.model_copy(update={
            "navdata": self._front.get_extra_info("sockname")[1],
            "video": self._video.sockets[0].getsockname()[1],
        })

    async def _relay_video(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        sim_reader, sim_writer = await asyncio.open_connection("127.0.0.1", self.sim_ports.video)

        async def pump(source: asyncio.StreamReader, sink: asyncio.StreamWriter, cuttable: bool) -> None:
            while data := await source.read(65536):
                if not (cuttable and self.video_cut):  # cut: read and drop, as a link that carries nothing
                    sink.write(data)
                    await sink.drain()

        tasks = [asyncio.create_task(pump(sim_reader, writer, True)), asyncio.create_task(pump(reader, sim_writer, False))]
        self._tasks += tasks
        try:
            await asyncio.gather(*tasks)
        except (ConnectionError, asyncio.CancelledError):
            pass
        finally:
            writer.close()
            sim_writer.close()

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._video.close()
        self._front.close()
        self._back.close()


@contextlib.contextmanager
def stopped_by_ctrl_c(argv: list[str], cwd: Path, env: dict[str, str]) -> Iterator[subprocess.Popen]:
    """A helideck process (stdout and stderr merged, as text) that must exit 0 on Ctrl-C at the end of the block."""
    process = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        yield process
        process.send_signal(signal.SIGINT)  # our own child, by its pid
        out, _ = process.communicate(timeout=60)
        assert process.returncode == 0, out[-2000:]
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()


def control_lateness_allowed(settings, beat) -> float:  # noqa: ANN001 - Settings, tests.metronome.Metronome
    """How late a control tick may come, on this machine right now: one period, plus what the event loop
    itself was stalled (``beat`` measured it beside the daemon), plus a tenth of that stall for the backlog it
    leaves (navdata at up to 200 Hz, frames) that the loop works off before the tick comes round, plus 50 ms."""
    return 1.0 / settings.control.rate_hz + 1.1 * beat.stall_s + 0.05


def transitions(daemon: FlightDaemon, kind: str | None = None) -> list:
    return [tr for tr in daemon.transition_log() if kind is None or tr.kind == kind]


def on_pad(line: dict, radius: float) -> bool:
    x, y, _ = line["body_position_l"]
    return (x * x + y * y) ** 0.5 <= radius
