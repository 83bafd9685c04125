"""The built-in simulator as a child process, on free loopback ports.

A separate process because the simulator renders and H.264-encodes 30
frames a second: in the daemon's process that work would compete with the
control loop and the emergency stop for the interpreter. The daemon talks
to it only through the AR.Drone's sockets, exactly as to a real drone.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import sys
from collections import deque

from daemon.errors import HelideckError
from daemon.settings import command_line_overrides
from drivers.ardrone2.settings import DriverPorts


class SimulatorError(HelideckError):
    """The simulator process did not start (its own error message is included)."""


class SimulatorProcess:
    """``async with SimulatorProcess(config) as sim:`` → ``sim.ports`` (driver ports), ``sim.truth_port``."""

    def __init__(self, config_path: str | None = None, *, scenario: str | None = None, seed: int | None = None, fast: bool = False, nice: int = 0, start_timeout_s: float = 60.0) -> None:
        self._args = [sys.executable, "-m", "daemon.cli"]
        if config_path:
            self._args += ["--config", str(config_path)]
        for assignment in command_line_overrides():  # the child sees this process's --set layer (the environment it inherits)
            self._args += ["--set", assignment]
        self._args += ["sim", "--ports", "0,0,0,0,0"]
        if scenario:
            self._args += ["--scenario", str(scenario)]
        if seed is not None:
            self._args += ["--seed", str(seed)]
        if fast:
            self._args.append("--fast")
        self._start_timeout_s = start_timeout_s
        self._nice = nice  # > 0: the simulator stands in for a drone's own computer, not for ours
        self._process: asyncio.subprocess.Process | None = None
        self._stderr: deque[str] = deque(maxlen=20)
        self._drains: list[asyncio.Task] = []
        self.ports: DriverPorts | None = None
        self.truth_port: int | None = None
        self.ready: dict = {}

    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    async def __aenter__(self) -> "SimulatorProcess":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        nice = self._nice
        self._process = await asyncio.create_subprocess_exec(
            *self._args, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE, stdin=asyncio.subprocess.DEVNULL, env=env,
            preexec_fn=(lambda: os.nice(nice)) if nice else None,
        )
        self._drains.append(asyncio.create_task(self._drain_stderr()))
        try:
            async with asyncio.timeout(self._start_timeout_s):
                line = await self._process.stdout.readline()
        except TimeoutError:
            await self.close()
            raise SimulatorError(f"simulator did not report ready within {self._start_timeout_s:g} s") from None
        try:
            ready = json.loads(line)
            ports = ready["ports"]
        except (ValueError, KeyError, TypeError):
            await self._process.wait()
            await asyncio.sleep(0.05)
            await self.close()
            detail = " / ".join(self._stderr) or line.decode(errors="replace").strip() or "no output"
            raise SimulatorError(f"simulator failed to start: {detail}") from None
        self.ready = ready
        self.ports = DriverPorts(at=ports["at"], navdata=ports["navdata"], video=ports["video"], control=ports["control"])
        self.truth_port = ports.get("truth")
        self._drains.append(asyncio.create_task(self._drain_stdout()))

    async def _drain_stderr(self) -> None:
        while line := await self._process.stderr.readline():
            self._stderr.append(line.decode(errors="replace").rstrip())

    async def _drain_stdout(self) -> None:
        while await self._process.stdout.readline():
            pass

    def kill(self) -> None:
        if self._process is not None and self._process.returncode is None:
            self._process.kill()

    async def close(self) -> None:
        process = self._process
        if process is not None and process.returncode is None:
            process.send_signal(signal.SIGINT)
            try:
                async with asyncio.timeout(5.0):
                    await process.wait()
            except TimeoutError:
                process.kill()
                await process.wait()
        for task in self._drains:
            task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await asyncio.gather(*self._drains, return_exceptions=True)
        self._drains.clear()
