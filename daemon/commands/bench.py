"""``helideck bench NAME --json``: print speed figures for one part, or ``all``."""

from __future__ import annotations

import argparse
import importlib
import json

# name → module in daemon.bench
BENCHMARKS: dict[str, str] = {
    "vision": "vision",
    "driver": "driver",
    "sim": "sim",
    "flight": "flight",
    "estop": "estop",
    "web": "web",
    "latency": "latency",
    "study": "study",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bench", help="time a part of helideck (or all of them); print figures")
    names = parser.add_subparsers(dest="bench", required=True, metavar="NAME")
    for name, module in BENCHMARKS.items():
        bench = importlib.import_module(f"daemon.bench.{module}")
        sub = names.add_parser(name, help=bench.__doc__.splitlines()[0])
        bench.add_arguments(sub)
        sub.add_argument("--json", action="store_true", help="print one JSON object")
        sub.set_defaults(func=_run_one, bench_module=module)
    every = names.add_parser("all", help="run every benchmark with its defaults")
    every.add_argument("--json", action="store_true", help="print one JSON object")
    every.set_defaults(func=_run_all)


def _print(result: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(result))
    else:
        print(json.dumps(result, indent=2))


def _run_one(args: argparse.Namespace) -> int:
    _print(importlib.import_module(f"daemon.bench.{args.bench_module}").run(args), args.json)
    return 0


def _run_all(args: argparse.Namespace) -> int:
    results = {}
    for name, module in BENCHMARKS.items():
        bench = importlib.import_module(f"daemon.bench.{module}")
        parser = argparse.ArgumentParser()
        bench.add_arguments(parser)
        sub_args = parser.parse_args([])
        sub_args.config = args.config
        results[name] = bench.run(sub_args)
    _print(results, args.json)
    return 0
