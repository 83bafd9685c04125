"""The simulator's ground truth, read for the console's overlay and the recording only — never by an estimator.

It arrives on its own TCP port (not one the drone has), as JSON lines; the
reader reconnects when the simulator restarts and ignores malformed lines.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Callable

from daemon import recorder as rec
from daemon.components.recording import Recording

RECONNECT_PAUSE_S = 0.5


class TruthOverlay:
    """``latest`` is the newest truth line, stamped ``received_t`` with the daemon's clock; None before the first."""

    def __init__(self, host: str, port: int, recording: Recording, now: Callable[[], float]) -> None:
        self._host = host
        self._port = port
        self._recording = recording
        self._now = now
        self.latest: dict | None = None

    async def run(self) -> None:
        while True:
            try:
                reader, writer = await asyncio.open_connection(self._host, self._port)
            except OSError:
                await asyncio.sleep(RECONNECT_PAUSE_S)
                continue
            try:
                while line := await reader.readline():
                    self._take(line)
            finally:
                writer.close()
                with contextlib.suppress(Exception):
                    await writer.wait_closed()
            await asyncio.sleep(RECONNECT_PAUSE_S)

    def _take(self, line: bytes) -> None:
        try:
            truth = json.loads(line)
        except ValueError:
            return
        if isinstance(truth, dict):
            truth["received_t"] = self._now()
            self.latest = truth
            self._recording.record(rec.TRUTH_TOPIC, truth["received_t"], truth)
