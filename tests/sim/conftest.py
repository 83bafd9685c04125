"""Fixtures of the simulator tests: a served simulator on free loopback ports, in its own thread and loop."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from drivers.simulator.server import BoundPorts, SimServer
from drivers.simulator.settings import SimPorts

FREE_PORTS = SimPorts(at=0, navdata=0, video=0, control=0, truth=0)


@contextmanager
def served(settings, scenario: str = "default", seed: int = 1, fast: bool = False) -> Iterator[tuple[SimServer, BoundPorts]]:
    """Run a SimServer on free ports in a background event loop (the blocking test client stays foreign to it)."""
    ready = threading.Event()
    box: dict = {}

    def serve() -> None:
        async def main() -> None:
            server = SimServer(settings, scenario, seed, fast=fast, ports=FREE_PORTS)
            box["ports"] = await server.start()
            box["server"] = server
            box["stop"] = asyncio.Event()
            box["loop"] = asyncio.get_running_loop()
            ready.set()
            try:
                await box["stop"].wait()
            finally:
                await server.close()

        try:
            asyncio.run(main())
        except BaseException as error:  # surfaced by the fixture below
            box["error"] = error
            ready.set()

    thread = threading.Thread(target=serve, name="sim-server", daemon=True)
    thread.start()
    assert ready.wait(30), "simulator did not start"
    if "error" in box:
        raise box["error"]
    try:
        yield box["server"], box["ports"]
    finally:
        box["loop"].call_soon_threadsafe(box["stop"].set)
        thread.join(10)
        assert "error" not in box, box.get("error")


@pytest.fixture
def sim_server(settings):
    with served(settings) as pair:
        yield pair
