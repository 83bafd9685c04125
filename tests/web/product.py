"""Start the real product — ``helideck run`` with the built-in simulator — as a child process.

The browser tests drive exactly what an operator runs: the CLI, the flight
daemon, the simulator speaking the AR.Drone protocol on loopback, and the
console, on a free port. Its output is kept for the failure message.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import re
import signal
import sys
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path

from tests.conftest import REPO

CONSOLE_LINE = re.compile(r"console on (http://\S+?)/?\s*$")
START_TIMEOUT_S = 90.0
STOP_TIMEOUT_S = 25.0


@dataclass
class RunningProduct:
    url: str
    process: asyncio.subprocess.Process
    output: list[str] = field(default_factory=list)

    def log(self) -> str:
        return "".join(self.output[-80:])


@contextlib.asynccontextmanager
async def helideck_run(workdir: Path, *extra: str, config: Path = REPO / "config.toml") -> AsyncIterator[RunningProduct]:
    """``helideck run --sim --port 0`` in ``workdir`` (recordings land there); SIGINT and wait on exit."""
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "PYTHONUNBUFFERED": "1"}
    process = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "daemon.cli", "--config", str(config), "run", "--sim", "--port", "0", "--no-gamepad", *extra,
        cwd=workdir, env=env, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT,
    )
    output: list[str] = []
    found: asyncio.Future[str] = asyncio.get_running_loop().create_future()

    async def drain() -> None:
        assert process.stdout is not None
        async for raw in process.stdout:
            line = raw.decode(errors="replace")
            output.append(line)
            match = CONSOLE_LINE.search(line)
            if match and not found.done():
                found.set_result(match.group(1))
        if not found.done():
            found.set_exception(RuntimeError("helideck run exited before the console came up:\n" + "".join(output[-60:])))

    reader = asyncio.create_task(drain())
    try:
        url = await asyncio.wait_for(found, START_TIMEOUT_S)
        yield RunningProduct(url, process, output)
    finally:
        if process.returncode is None:
            process.send_signal(signal.SIGINT)  # our own child, by its pid
            try:
                await asyncio.wait_for(process.wait(), STOP_TIMEOUT_S)
            except TimeoutError:
                process.kill()
                await process.wait()
        reader.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await reader
