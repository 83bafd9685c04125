"""What `helideck run` and `helideck preflight` fly: a real AR.Drone 2.0 or the built-in simulator.

Both commands take the same ``--drone HOST | --sim [--scenario FILE] [--seed N]``
and connect the same way, so a preflight checks exactly the link a flight
would use: without ``--drone`` (and unless ``[daemon] target = "drone"``) the
simulator runs as a child process on free loopback ports.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import TextIO

from daemon.errors import CommandError


def add_target_arguments(parser: argparse.ArgumentParser) -> None:
    target = parser.add_mutually_exclusive_group()
    target.add_argument("--drone", metavar="HOST", help="the AR.Drone 2.0 at HOST (its Wi-Fi address, e.g. 192.168.1.1)")
    target.add_argument("--sim", action="store_true", help="the built-in simulator (the default unless [daemon] target = \"drone\")")
    parser.add_argument("--scenario", metavar="FILE", help="simulator scenario: a TOML file or a built-in name")
    parser.add_argument("--seed", type=int, help="simulator random seed")


@dataclass(frozen=True, slots=True)
class TargetChoice:
    simulated: bool
    drone_host: str | None  # the real drone's address (None for the simulator)
    scenario: str | None
    seed: int | None


def choose_target(args: argparse.Namespace, settings) -> TargetChoice:  # noqa: ANN001 - daemon.settings.Settings
    """The target the arguments and ``[daemon] target`` name; contradictory arguments are a :class:`CommandError`."""
    if args.drone and (args.scenario or args.seed is not None):
        raise CommandError("--scenario and --seed apply to the simulator, not to --drone")
    simulated = not args.drone and (args.sim or settings.daemon.target == "sim")
    if not simulated and (args.scenario or args.seed is not None):
        raise CommandError("--scenario and --seed need the simulator ([daemon] target = \"drone\"; pass --sim)")
    return TargetChoice(simulated, None if simulated else (args.drone or settings.driver.host), args.scenario, args.seed)


@contextlib.asynccontextmanager
async def open_target(choice: TargetChoice, settings, config_path: str | None, out: TextIO = sys.stdout) -> AsyncIterator:  # noqa: ANN001
    """The :class:`LinkTarget` to connect to; for the simulator, its process runs for the duration of the block.

    Progress lines go to ``out`` (stderr when stdout carries JSON).
    """
    from daemon.runtime import LinkTarget
    from daemon.sim_process import SimulatorProcess

    if not choice.simulated:
        print(f"helideck: connecting to the drone at {choice.drone_host}", file=out, flush=True)
        yield LinkTarget(choice.drone_host, settings.driver.ports, simulated=False)
        return
    async with SimulatorProcess(config_path, scenario=choice.scenario, seed=choice.seed) as sim:
        print(f"helideck: simulator running (scenario {choice.scenario or 'default'}, pid {sim.pid})", file=out, flush=True)
        print("helideck: connecting to the simulator at 127.0.0.1", file=out, flush=True)
        yield LinkTarget("127.0.0.1", sim.ports, simulated=True, truth_port=sim.truth_port)
