"""The daemon's coroutines under supervision: a crashed loop is reported and started again.

A dead control loop (or navdata loop: 3 s of silence lands the drone) is
no option, so an exception in a stream is logged, reported through
``on_crash`` and the coroutine restarted after a short pause; a stream that
simply ends (the drone connection closed) is not restarted.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable

log = logging.getLogger(__name__)

RESTART_PAUSE_S = 0.1  # long enough not to spin on a persistent fault, short against the 0.5 s navdata-silence rule
CLOSE_GRACE_S = 5.0  # a cancelled coroutine ends in milliseconds; one that ignores the cancel must not hang the exit

CoroutineMaker = Callable[[], Awaitable[None]]


class TaskSupervisor:
    """Named, guarded tasks: ``spawn`` starts one, ``respawn`` restarts it, ``close`` cancels all and waits."""

    def __init__(self, on_crash: Callable[[str, Exception], None]) -> None:
        self._on_crash = on_crash
        self._tasks: dict[str, asyncio.Task] = {}
        self._makers: dict[str, CoroutineMaker] = {}

    def spawn(self, name: str, make: CoroutineMaker) -> None:
        self._makers[name] = make
        self._tasks[name] = asyncio.create_task(self._guarded(name, make), name=f"daemon-{name}")

    def respawn(self, name: str) -> None:
        """Cancel the task called ``name`` and start its coroutine afresh (e.g. on a new vision worker)."""
        old = self._tasks.get(name)
        if old is not None:
            old.cancel()
        self.spawn(name, self._makers[name])

    async def _guarded(self, name: str, make: CoroutineMaker) -> None:
        while True:
            try:
                await make()
                return  # the stream ended (e.g. the drone connection closed)
            except asyncio.CancelledError:
                raise
            except Exception as error:
                log.exception("daemon coroutine %s crashed; restarting it", name)
                self._on_crash(name, error)
                await asyncio.sleep(RESTART_PAUSE_S)

    async def close(self) -> None:
        """Cancel every task and wait for them, at most ``CLOSE_GRACE_S``: the drone must still be closed after."""
        tasks = list(self._tasks.values())
        for task in tasks:
            task.cancel()
        if tasks:
            _, stuck = await asyncio.wait(tasks, timeout=CLOSE_GRACE_S)
            if stuck:
                log.error("daemon coroutines still running %g s after their cancel: %s", CLOSE_GRACE_S, ", ".join(sorted(t.get_name() for t in stuck)))
        self._tasks.clear()
