"""``helideck config show [--json]`` and ``helideck config defaults``: what the settings are, and why.

``show`` prints every effective value as a TOML line with the layer it came
from (``default``, the user's file, a ``HELIDECK_*`` variable, ``command
line``), so "why does it do that" is answered without reading three places.
``defaults`` prints the shipped ``config.toml``, comments and all: the
reference to copy keys from into a file of one's own.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator, Mapping
from typing import Any

from daemon.config_layers import DEFAULT_SOURCE, Key
from daemon.field.config_edit import format_key, format_value
from daemon.settings import ResolvedSettings, resolve_settings, shipped_config_text


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("config", help="show the effective settings and where each came from; print the shipped defaults")
    actions = parser.add_subparsers(dest="config_action", required=True, metavar="ACTION")
    show = actions.add_parser("show", help="every effective setting with its source (default, file, HELIDECK_* variable, command line)")
    show.add_argument("--json", action="store_true", help="one JSON object: layers, and per key its value and source")
    show.set_defaults(func=run_show)
    defaults = actions.add_parser("defaults", help="print the shipped config.toml (every key, its default and its meaning)")
    defaults.set_defaults(func=run_defaults)


def leaves(values: Mapping[str, Any], prefix: Key = ()) -> Iterator[tuple[Key, Any]]:
    """``(key, value)`` for every leaf of nested tables, in the schema's order."""
    for name, value in values.items():
        if isinstance(value, Mapping):
            yield from leaves(value, prefix + (name,))
        else:
            yield prefix + (name,), value


def effective(resolved: ResolvedSettings) -> list[tuple[Key, Any, str]]:
    """``(key, value, source)`` for every effective setting, values as JSON/TOML types."""
    dumped = resolved.settings.model_dump(mode="json")
    return [(key, value, resolved.sources.get(key, DEFAULT_SOURCE)) for key, value in leaves(dumped)]


def run_show(args: argparse.Namespace) -> int:
    resolved = resolve_settings(args.config)
    rows = effective(resolved)
    if args.json:
        settings = {".".join(key): {"value": value, "source": source} for key, value, source in rows}
        print(json.dumps({"layers": list(resolved.layers), "settings": settings}))
        return 0
    print(f"# layers, lowest first: {', '.join(resolved.layers)}")
    for key, value, source in rows:  # each line is TOML: the output is itself a complete settings file
        print(f"{'.'.join(format_key(part) for part in key)} = {format_value(value)}  # {source}")
    return 0


def run_defaults(args: argparse.Namespace) -> int:
    sys.stdout.write(shipped_config_text())
    return 0
