"""``helideck eval NAME``: run an experiment in the built-in simulator and print its tables.

Every module listed in :data:`EVALUATIONS` (in ``daemon.eval``) exposes
``add_arguments(parser)``, ``run(args) -> dict`` and, optionally,
``markdown(result) -> str``. ``--json`` prints the result as one JSON
object; otherwise the Markdown tables are printed.
"""

from __future__ import annotations

import argparse
import importlib
import json

# name → module in daemon.eval
EVALUATIONS: dict[str, str] = {
    "hover": "hover",
    "step": "step",
    "rotate": "rotate",
    "landing": "landing",
    "envelope": "envelope",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("eval", help="reproduce the thesis' experiments in the simulator; print tables")
    names = parser.add_subparsers(dest="evaluation", required=True, metavar="NAME")
    for name, module in EVALUATIONS.items():
        mod = importlib.import_module(f"daemon.eval.{module}")
        sub = names.add_parser(name, help=mod.__doc__.splitlines()[0])
        mod.add_arguments(sub)
        sub.add_argument("--json", action="store_true", help="print one JSON object")
        sub.add_argument("--markdown", metavar="FILE", help="also write the Markdown tables to FILE")
        sub.add_argument("--plots", metavar="DIR", help="write PNG plots into DIR")
        sub.set_defaults(func=_run, eval_module=module)


def _run(args: argparse.Namespace) -> int:
    mod = importlib.import_module(f"daemon.eval.{args.eval_module}")
    result = mod.run(args)
    text = mod.markdown(result) if hasattr(mod, "markdown") else json.dumps(result, indent=2)
    if args.markdown:
        with open(args.markdown, "w", encoding="utf-8") as handle:
            handle.write(text)
    print(json.dumps(result) if args.json else text)
    return 0
