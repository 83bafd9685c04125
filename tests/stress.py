"""``make test-stress``: the suite beside CPU-bound processes, then the ``realtime`` subset many times in a row.

A test that passes only on an idle machine fails in CI the day something
else runs beside it. This runs the whole suite (``--suite-runs`` times) while
``--hogs`` busy loops (``while True: pass``, one process each) compete for the cores, then the
timing-sensitive subset (``-m realtime``) ``--realtime-runs`` times in a
row with the hogs still running, and prints each run's counts and wall
time. No reruns: every run counts, and the exit status is non-zero when
any run failed.

    python -m tests.stress [--hogs 2] [--suite-runs 2] [--realtime-runs 10] [--skip-suite] [-- PYTEST_ARGS...]
"""

from __future__ import annotations

import argparse
import contextlib
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
# pytest's last line, e.g. "1 failed, 225 passed, 3 deselected in 307.04s (0:05:07)" (with or without "=" around it)
SUMMARY = re.compile(r"(\d+ (?:passed|failed|errors?|skipped|deselected)\b.*?) in [\d.]+s")


@dataclass(frozen=True)
class Run:
    name: str
    returncode: int
    summary: str
    wall_s: float

    def line(self) -> str:
        verdict = "ok" if self.returncode == 0 else f"FAILED (exit {self.returncode})"
        return f"{self.name}: {verdict}: {self.summary} in {self.wall_s:.0f} s"


@contextlib.contextmanager
def cpu_hogs(count: int) -> Iterator[list[subprocess.Popen]]:
    """``count`` processes that spin on a core each; stopped (by their own handles) on exit."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        yield hogs
    finally:
        for hog in hogs:
            hog.terminate()
        for hog in hogs:
            hog.wait(10)


def run_pytest(name: str, args: list[str]) -> Run:
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args]
    print(f"--- {name}: {' '.join(command[1:])}", flush=True)
    started = time.monotonic()
    process = subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    summary = "no summary line"
    assert process.stdout is not None
    for line in process.stdout:
        sys.stdout.write(line)
        if match := SUMMARY.search(line):
            summary = match.group(1)
    returncode = process.wait()
    run = Run(name, returncode, summary, time.monotonic() - started)
    print(run.line(), flush=True)
    return run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.stress", description=__doc__.split("\n\n")[0])
    parser.add_argument("--hogs", type=int, default=2, help="CPU-bound processes beside the tests (default 2)")
    parser.add_argument("--suite-runs", type=int, default=2, help="runs of the whole suite in a row (default 2)")
    parser.add_argument("--realtime-runs", type=int, default=10, help="runs of the realtime subset in a row (default 10)")
    parser.add_argument("--skip-suite", action="store_true", help="only the realtime runs")
    parser.add_argument("pytest_args", nargs="*", help="passed to every pytest run (after --)")
    options = parser.parse_args(argv)
    if min(options.hogs, options.suite_runs, options.realtime_runs) < 0:
        parser.error("--hogs, --suite-runs and --realtime-runs must be >= 0")
    runs: list[Run] = []
    started = time.monotonic()
    with cpu_hogs(options.hogs):
        for index in range(0 if options.skip_suite else options.suite_runs):
            runs.append(run_pytest(f"whole suite, run {index + 1}/{options.suite_runs}, beside {options.hogs} CPU hogs", options.pytest_args))
        for index in range(options.realtime_runs):
            runs.append(run_pytest(f"realtime subset, run {index + 1}/{options.realtime_runs}, beside {options.hogs} CPU hogs", ["-m", "realtime", *options.pytest_args]))
    print(f"\n=== test-stress: {sum(r.returncode == 0 for r in runs)}/{len(runs)} runs passed in {time.monotonic() - started:.0f} s")
    for run in runs:
        print("  " + run.line())
    return 0 if all(r.returncode == 0 for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
