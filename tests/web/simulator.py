"""The built-in simulator in its own process (as in flight: never sharing the daemon's loop or GIL).

Runs ``drivers.simulator.server.SimServer`` on free loopback ports and
reads the bound ports from its first output line.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import sys
from collections.abc import AsyncIterator

from tests.conftest import REPO

_CHILD = """
import asyncio, json, sys
from daemon.settings import load_settings
from drivers.simulator.server import SimServer
from drivers.simulator.settings import SimPorts

async def main():
    settings = load_settings(sys.argv[1])
    server = SimServer(settings, sys.argv[2] or None, None, ports=SimPorts(at=0, navdata=0, video=0, control=0, truth=0))
    ports = await server.start()
    print(json.dumps(ports.as_dict()), flush=True)
    try:
        await server.run(None)
    finally:
        await server.close()

try:
    asyncio.run(main())
except KeyboardInterrupt:
    pass
"""


@contextlib.asynccontextmanager
async def simulator_process(scenario: str = "") -> AsyncIterator[dict[str, int]]:
    process = await asyncio.create_subprocess_exec(
        sys.executable, "-c", _CHILD, str(REPO / "config.toml"), scenario, cwd=REPO, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
    )
    try:
        assert process.stdout is not None
        line = await asyncio.wait_for(process.stdout.readline(), 60)
        if not line:
            err = await process.stderr.read() if process.stderr else b""
            raise RuntimeError(f"simulator did not start:\n{err.decode(errors='replace')[-3000:]}")
        yield json.loads(line)
    finally:
        if process.returncode is None:
            process.send_signal(signal.SIGINT)
            try:
                await asyncio.wait_for(process.wait(), 10)
            except TimeoutError:
                process.kill()
                await process.wait()
