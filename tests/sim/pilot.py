"""Drive an in-process Simulation the way a client does: commands at ~30 Hz, physics in between."""

from __future__ import annotations

from collections.abc import Callable

from drivers.ardrone2.at import AtEncoder, pcmd_from_flu
from drivers.ardrone2.navdata import Navdata, parse_navdata
from drivers.simulator.simulation import Simulation

COMMAND_PERIOD_TICKS = 7  # 35 ms at 5 ms physics: about the SDK's 30 Hz


class Pilot:
    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.at = AtEncoder()
        self.packets: list[bytes] = []

    def send(self, *commands: bytes) -> None:
        self.sim.apply_datagram(b"".join(commands))

    def setup(self, demo: bool = True) -> None:
        self.send(self.at.config("general:navdata_demo", "TRUE" if demo else "FALSE"), self.at.ctrl(5))

    def fly(self, seconds: float, takeoff: bool = True, flu: tuple[float, float, float, float] | None = None,
            every_tick: Callable[[Simulation], None] | None = None, send: bool = True) -> Navdata:
        """Keep sending REF (+ PCMD: hover, or FLU roll/pitch/gaz/yaw) for ``seconds`` of simulated time."""
        ticks = round(seconds / self.sim.dt)
        for i in range(ticks):
            if send and i % COMMAND_PERIOD_TICKS == 0:
                ref = self.at.ref(takeoff=takeoff)  # numbered first: it goes first in the datagram
                pcmd = self.at.pcmd(0, 0, 0, 0, hover=True) if flu is None else self.at.pcmd(*pcmd_from_flu(*flu))
                self.send(ref, pcmd)
            due = self.sim.tick()
            if due.navdata:
                self.packets.append(self.sim.navdata_packet())
            if every_tick is not None:
                every_tick(self.sim)
        return parse_navdata(self.sim.navdata_packet())

    def take_off(self) -> Navdata:
        self.setup()
        return self.fly(5.0)
