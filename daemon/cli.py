"""The ``helideck`` command line: one sub-command per module in ``daemon.commands``.

Every module listed in :data:`COMMANDS` exposes ``register(subparsers)``,
which adds its parser and sets ``func(args) -> int``. Errors derived from
:class:`HelideckError` become one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from daemon.errors import HelideckError

COMMANDS: tuple[str, ...] = (
    "estimate",
    "eval",
    "bench",
    "sim",
    "inspect",
    "run",
    "preflight",
    "replay",
    "pad",
    "calibrate",
    "tune",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="helideck", description="Find, track and land a Parrot AR.Drone 2.0 on a helipad on a moving ship.")
    parser.add_argument("--config", metavar="FILE", help="configuration file (default: ./config.toml)")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"daemon.commands.{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except HelideckError as error:
        print(f"helideck: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
