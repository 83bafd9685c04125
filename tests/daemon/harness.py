"""Run the real flight daemon against the real simulator (a child process on free ports) for a test."""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path

from daemon.runtime import FlightDaemon, LinkTarget
from daemon.sim_process import SimulatorProcess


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
async def flight(settings, scenario_toml: str, tmp_path: Path, *, seed: int = 1, ports_override: Callable | None = None, **daemon_kwargs) -> AsyncIterator[tuple[FlightDaemon, SimulatorProcess, TruthLog]]:  # noqa: ANN001
    """Simulator with ``scenario_toml`` + daemon + a truth reader; ``ports_override(ports)`` may reroute the driver."""
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(scenario_toml)
    daemon_kwargs.setdefault("gamepad", False)
    daemon_kwargs.setdefault("record", False)
    async with SimulatorProcess(None, scenario=str(scenario), seed=seed) as sim:
        ports = ports_override(sim.ports) if ports_override else sim.ports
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


def transitions(daemon: FlightDaemon, kind: str | None = None) -> list:
    return [tr for tr in daemon.transition_log() if kind is None or tr.kind == kind]


def on_pad(line: dict, radius: float) -> bool:
    x, y, _ = line["body_position_l"]
    return (x * x + y * y) ** 0.5 <= radius
