"""Run the preflight on the live link: gather the evidence, judge it, keep the verdict for the take-off warning.

Most evidence is already there: the navdata, video and vision components keep
the last ``[preflight] window_s`` of their samples. Two things are asked of
the drone now: a few CONFIG round trips (each waits for the command-ack bit
in navdata and for it to clear again — the AT round trip) and the
configuration file on TCP 5559. Runs are serialised; a run never touches the
flight state.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
from collections.abc import Callable
from pathlib import Path

from daemon.components.gamepad_input import GamepadInput
from daemon.components.navdata import NavdataStream
from daemon.components.link import LinkTarget
from daemon.components.video import VideoStream
from daemon.components.vision import VisionResults
from daemon.interface import PreflightReport, PreflightVerdict
from daemon.preflight.checks import Evidence, evaluate
from drivers.ardrone2.drone import Drone
from drivers.ardrone2.errors import DriverError


def free_bytes(directory: Path) -> int | None:
    """Bytes free for an unprivileged writer on the file system ``directory`` is (or will be created) on."""
    path = directory.resolve()
    while not path.exists() and path != path.parent:
        path = path.parent
    try:
        stat = os.statvfs(path)
    except OSError:
        return None
    return stat.f_bavail * stat.f_frsize


class PreflightRunner:
    """``run()`` checks now and returns the report; ``verdict`` is the latest in brief (None before the first)."""

    def __init__(
        self,
        settings,  # noqa: ANN001 - daemon.settings.Settings
        target: LinkTarget,
        drone: Drone,
        navdata: NavdataStream,
        video: VideoStream,
        vision: VisionResults,
        gamepad: GamepadInput | None,
        recording_wanted: bool,
        now: Callable[[], float],
    ) -> None:
        self._settings = settings
        self._target = target
        self._drone = drone
        self._navdata = navdata
        self._video = video
        self._vision = vision
        self._gamepad = gamepad
        self.recording_wanted = recording_wanted
        self._now = now
        self._lock = asyncio.Lock()
        self.verdict: PreflightVerdict | None = None

    async def run_when_ready(self) -> PreflightReport:
        """Once the vision worker runs and the windows are full: the daemon's own first preflight, so the state
        (and a take-off) carries a verdict without anyone asking."""
        with contextlib.suppress(RuntimeError):  # a worker that does not start is what the checks report
            await self._vision.worker.wait_ready()
        await asyncio.sleep(self._settings.preflight.window_s)
        return await self.run()

    async def run(self) -> PreflightReport:
        async with self._lock:
            round_trips, at_error = await self._time_round_trips()
            config, config_error = await self._read_config()
            directory = Path(self._settings.recorder.directory)
            free = await asyncio.to_thread(free_bytes, directory) if self.recording_wanted else None  # a slow disk never stalls the loop
            report = evaluate(self._evidence(round_trips, at_error, config, config_error, directory, free), self._settings)
            self.verdict = PreflightVerdict(go=report.go, failed=[c.name for c in report.checks if not c.ok], t=self._now())
            return report

    async def _time_round_trips(self) -> tuple[list[float], str | None]:
        """CONFIG of a value the drone already has (the navdata mode it was connected with): harmless, acknowledged like any."""
        value = "TRUE" if self._settings.driver.navdata_demo else "FALSE"
        times: list[float] = []
        try:
            for _ in range(self._settings.preflight.at_probes):
                start = self._now()
                await self._drone.set_config("general:navdata_demo", value)
                times.append(self._now() - start)
        except DriverError as error:
            return times, str(error)
        return times, None

    async def _read_config(self) -> tuple[dict[str, str] | None, str | None]:
        try:
            return await self._drone.read_config(), None
        except DriverError as error:
            return None, str(error)

    def _evidence(self, round_trips: list[float], at_error: str | None, config: dict | None, config_error: str | None, directory: Path, free: int | None) -> Evidence:  # noqa: E501
        t = self._now()
        nav = self._navdata.latest
        gamepad = self._gamepad
        return Evidence(
            simulated=self._target.simulated,
            navdata=self._navdata.sequences.samples(t),
            frames=self._video.frames.samples(t),
            fixes=self._vision.fixes.samples(t),
            battery_percent=float(nav.battery_percent) if nav is not None and nav.battery_percent is not None else None,
            altitude_m=nav.flu.altitude if nav is not None and nav.flu is not None else None,
            at_round_trips_s=round_trips,
            at_error=at_error,
            drone_config=config,
            config_error=config_error,
            worker_alive=bool(self._vision.worker is not None and self._vision.worker.alive),
            gamepad_wanted=gamepad is not None,
            gamepad_name=(gamepad.pad.name or "gamepad") if gamepad is not None and gamepad.pad.connected else None,
            recording_wanted=self.recording_wanted,
            recording_dir=directory,
            free_bytes=free,
        )
