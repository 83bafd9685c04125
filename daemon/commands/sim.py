"""``helideck sim``: serve the built-in AR.Drone 2.0 simulator on loopback until interrupted.

Prints one JSON line when ready (scenario, seed, mode and the bound ports,
useful with ``--ports 0,0,0,0,0`` for free ports), then runs in real time or,
with ``--fast``, in lock-step with the AT datagrams it receives.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import sys

from daemon.errors import CommandError
from daemon.settings import load_settings
from drivers.simulator.scenario import bundled_scenarios, load_scenario
from drivers.simulator.settings import SimPorts

_PORT_NAMES = ("at", "navdata", "video", "control", "truth")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("sim", help="serve the built-in AR.Drone 2.0 simulator on 127.0.0.1")
    parser.add_argument("--scenario", metavar="FILE", help=f"scenario TOML or bundled name ({', '.join(bundled_scenarios())}); default from [sim]")
    parser.add_argument("--seed", type=int, help="random seed (default from [sim])")
    clock = parser.add_mutually_exclusive_group()
    clock.add_argument("--realtime", dest="fast", action="store_false", help="follow the wall clock (default)")
    clock.add_argument("--fast", dest="fast", action="store_true", help="lock-step: advance a fixed tick per AT datagram received")
    parser.add_argument("--ports", metavar="AT,NAV,VIDEO,CTRL[,TRUTH]", help="ports to bind (0 = any free one); default from [sim.ports]")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after this much simulated time")
    parser.set_defaults(func=run, fast=False)


def parse_ports(text: str, defaults: SimPorts) -> SimPorts:
    parts = [part.strip() for part in text.split(",")]
    if not 4 <= len(parts) <= 5:
        raise CommandError(f"--ports needs 4 or 5 comma-separated numbers ({','.join(_PORT_NAMES)}), got {text!r}")
    values = defaults.model_dump()
    for name, part in zip(_PORT_NAMES, parts):
        if not part.isdigit() or not 0 <= int(part) <= 65535:
            raise CommandError(f"--ports: {name} port {part!r} is not a number in 0..65535")
        values[name] = int(part)
    return SimPorts(**values)


def run(args: argparse.Namespace) -> int:
    from drivers.simulator.server import SimServer  # heavy imports (PyAV) only when serving

    logging.basicConfig(level=logging.WARNING, format="helideck sim: %(message)s", stream=sys.stderr)
    settings = load_settings(args.config)
    scenario = load_scenario(args.scenario or settings.sim.scenario)
    ports = parse_ports(args.ports, settings.sim.ports) if args.ports else settings.sim.ports
    if args.duration is not None and args.duration <= 0:
        raise CommandError(f"--duration must be positive, got {args.duration}")

    async def serve() -> None:
        server = SimServer(settings, scenario, args.seed, fast=args.fast, ports=ports)
        try:
            bound = await server.start()
        except OSError as error:
            raise CommandError(f"cannot bind the simulator's ports on {settings.sim.host}: {error.strerror or error}") from None
        try:
            ready = {"sim": "ready", "scenario": scenario.name, "seed": server.sim.seed, "mode": "fast" if args.fast else "realtime", "ports": bound.as_dict()}
            print(json.dumps(ready), flush=True)
            await server.run(args.duration)
        finally:
            await server.close()

    try:
        asyncio.run(serve())
    except KeyboardInterrupt:
        pass
    sys.stdout.flush()
    return 0
