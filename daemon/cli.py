"""The ``helideck`` command line: one sub-command per module in ``daemon.commands``.

Every module listed in :data:`COMMANDS` exposes ``register(subparsers)``,
which adds its parser and sets ``func(args) -> int``. Errors derived from
:class:`HelideckError` become one line per problem on stderr and exit status 2.

``--config FILE`` and ``--set KEY=VALUE`` (the command-line layer of the
settings) are accepted before the command and after it, by every command
that reads settings, as people type them.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from daemon.errors import CommandError, HelideckError
from daemon.settings import using_command_line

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
    "config",
)
# Commands that read no settings, so take no --config or --set of their own.
WITHOUT_SETTINGS: frozenset[str] = frozenset({"inspect"})
_CONFIG_HELP = "your settings file: only the keys it changes (default: $HELIDECK_CONFIG, else ./config.toml if present)"
_SET_HELP = "override one setting, e.g. --set control.rate_hz=40 (repeatable; above the file and HELIDECK_* variables)"


def _settings_options(parser: argparse.ArgumentParser, *, after_command: bool) -> None:
    """``--config``/``--set``; after the command they land in their own attributes (unset unless given)."""
    suffix, default = ("_after", argparse.SUPPRESS) if after_command else ("", None)
    parser.add_argument("--config", metavar="FILE", dest="config" + suffix, default=default, help=_CONFIG_HELP)
    parser.add_argument("--set", metavar="KEY=VALUE", action="append", dest="set" + suffix, default=default, help=_SET_HELP)


def _leaf_parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """The parsers that run a command (nested ones such as ``bench vision`` included)."""
    nested = [action for action in parser._actions if isinstance(action, argparse._SubParsersAction)]
    if not nested:
        return [parser]
    return [leaf for action in nested for child in dict.fromkeys(action.choices.values()) for leaf in _leaf_parsers(child)]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="helideck", description="Find, track and land a Parrot AR.Drone 2.0 on a helipad on a moving ship.")
    _settings_options(parser, after_command=False)
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"daemon.commands.{name}").register(subparsers)
    for name, command in subparsers.choices.items():
        if name not in WITHOUT_SETTINGS:
            for leaf in _leaf_parsers(command):
                _settings_options(leaf, after_command=True)
    return parser


def _merge_settings_options(args: argparse.Namespace) -> None:
    """One ``args.config`` and ``args.set`` whichever side of the command they were given on."""
    after = vars(args).pop("config_after", None)
    if after is not None:
        if args.config is not None and args.config != after:
            raise CommandError(f"--config given twice ({args.config} before the command, {after} after it): give one")
        args.config = after
    args.set = (args.set or []) + vars(args).pop("set_after", [])


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        _merge_settings_options(args)
        with using_command_line(args.set):
            return int(args.func(args) or 0)
    except HelideckError as error:
        for line in str(error).splitlines() or [""]:  # one problem per line (e.g. each unknown key)
            print(f"helideck: error: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader went away (`helideck config show | head`): nothing left to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
