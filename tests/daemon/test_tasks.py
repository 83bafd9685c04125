"""Cancellation ends the daemon's coroutines: a close never waits on a loop that ignored its cancel."""

from __future__ import annotations

import asyncio
import logging

import pytest

from daemon.components import tasks as tasks_module
from daemon.components.control import ControlLoop, TickSchedule
from daemon.components.tasks import TaskSupervisor


async def test_the_control_loops_wait_ends_on_a_cancel_that_arrives_with_a_wake_up() -> None:
    # Python 3.11's wait_for returned normally when the wake-up and the cancel came in one loop turn: the
    # control loop then ticked on for ever and the daemon's close hung (a 180 s timeout in CI).
    control = ControlLoop.__new__(ControlLoop)  # only the wait's attributes are needed
    control._wake = asyncio.Event()
    control._now = asyncio.get_running_loop().time
    control._wake_on_fix, control._pending_fix = True, None
    for _ in range(20):
        now = control._now()
        waiting = asyncio.create_task(control._wait(TickSchedule(30.0, 120.0, now), now + 10.0, now))
        await asyncio.sleep(0)
        control._wake.set()
        waiting.cancel()
        with pytest.raises(asyncio.CancelledError):
            await waiting
        control._wake.clear()


async def test_close_names_a_coroutine_that_ignores_its_cancel_and_still_returns(monkeypatch, caplog) -> None:
    monkeypatch.setattr(tasks_module, "CLOSE_GRACE_S", 0.2)
    release = asyncio.Event()

    async def stubborn() -> None:
        while not release.is_set():
            try:
                await asyncio.sleep(1.0)
            except asyncio.CancelledError:
                continue  # the bug being guarded against: a loop that swallows its cancel

    async def polite() -> None:
        await asyncio.sleep(10.0)

    supervisor = TaskSupervisor(on_crash=lambda name, error: None)
    supervisor.spawn("stubborn", stubborn)
    supervisor.spawn("polite", polite)
    await asyncio.sleep(0)
    with caplog.at_level(logging.ERROR, logger=tasks_module.__name__):
        await supervisor.close()
    assert "daemon-stubborn" in caplog.text and "daemon-polite" not in caplog.text
    release.set()
