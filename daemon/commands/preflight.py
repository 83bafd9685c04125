"""``helideck preflight``: connect as `helideck run` does, check link, drone, camera, battery, pad and disk, print a go/no-go.

The checks are the daemon's own (:mod:`daemon.preflight`), the same the
console's Preflight panel gets from ``GET /api/preflight``. The command waits
for the vision worker and one ``[preflight] window_s`` of navdata, video and
vision, then runs them once. Exit status 0 on a go, 1 on a no-go (2, as
everywhere, for bad arguments or configuration). Nothing is recorded and the
drone is not flown.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import sys

from daemon.commands.target import TargetChoice, add_target_arguments, choose_target, open_target
from daemon.interface import PreflightReport
from daemon.settings import load_settings

NO_GO_EXIT = 1


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "preflight", help="check link, drone configuration, camera, battery, pad and disk before a flight: go / no-go",
        description="Connect to the drone (or the simulator) as `helideck run` does and check it is fit to fly; "
        "exit status 1 on a no-go.",
    )
    add_target_arguments(parser)
    parser.add_argument("--no-gamepad", action="store_true", help="the flight will be without a gamepad (else one must be connected)")
    parser.add_argument("--no-record", action="store_true", help="the flight will not be recorded (else free disk space is checked)")
    parser.add_argument("--json", action="store_true", help='print {"go": ..., "checks": [{"name", "ok", "value", "limit", "advice"}, ...]}')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    settings = load_settings(args.config)
    choice = choose_target(args, settings)
    try:
        report = asyncio.run(_check(args, settings, choice))
    except KeyboardInterrupt:
        return 130
    print(report.model_dump_json() if args.json else format_report(report), flush=True)
    return 0 if report.go else NO_GO_EXIT


async def _check(args: argparse.Namespace, settings, choice: TargetChoice) -> PreflightReport:  # noqa: ANN001
    from daemon.runtime import FlightDaemon

    out = sys.stderr if args.json else sys.stdout
    async with open_target(choice, settings, args.config, out) as target:
        async with FlightDaemon(settings, target, record=False, gamepad=False if args.no_gamepad else None) as daemon:
            # This daemon records nothing; the flight it checks for will, unless told otherwise.
            daemon.preflight_runner.recording_wanted = settings.recorder.enabled and not args.no_record
            print(f"helideck: collecting {settings.preflight.window_s:g} s of navdata, video and vision", file=out, flush=True)
            with contextlib.suppress(RuntimeError):  # a worker that does not start fails the pad check, with the reason
                await daemon.worker.wait_ready()
            await asyncio.sleep(settings.preflight.window_s)
            return await daemon.preflight()


def format_report(report: PreflightReport) -> str:
    """A table: one row per check, advice under the rows that need it, the verdict last."""
    rows = [("check", "", "value", "limit")] + [(c.name, "ok" if c.ok else "FAIL", c.value, c.limit) for c in report.checks]
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    lines = []
    for row, check in zip(rows, [None, *report.checks]):
        lines.append("  ".join(cell.ljust(width) for cell, width in zip(row[:3], widths)) + "  " + row[3])
        if check is not None and check.advice:
            lines.append(f"    {'→' if not check.ok else 'note:'} {check.advice}")
    failed = [c.name for c in report.checks if not c.ok]
    lines.append("GO" if report.go else f"NO-GO: {', '.join(failed)}")
    return "\n".join(lines)
