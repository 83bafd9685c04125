"""Run a study's independent, deterministic jobs: here, in local processes (``--jobs``), or on a Dask cluster (``--scheduler``).

Every job is a picklable value and its function a module-level function, so
the same call runs in this process, in a spawned ``ProcessPoolExecutor`` or
on the workers of a ``distributed`` scheduler (``dask scheduler`` /
``dask worker tcp://HOST:8786`` on the machines, each with helideck
installed). Results come back in the order of the jobs, whatever order they
finish in; ``on_done`` hears of each as it finishes (progress).
"""

from __future__ import annotations

import multiprocessing
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any

from daemon.errors import CommandError


class ClusterError(CommandError):
    """The Dask scheduler cannot be reached, the ``distributed`` package is missing, or a job failed on a worker."""


def run_jobs(function: Callable[[Any], Any], jobs: Sequence[Any], *, workers: int = 1, scheduler: str | None = None, on_done: Callable[[int, Any], None] | None = None) -> list[Any]:
    """``[function(job) for job in jobs]``, spread over ``workers`` local processes or the cluster at ``scheduler``."""
    notify = on_done or (lambda index, result: None)
    if scheduler:
        return _on_cluster(function, jobs, scheduler, notify)
    if workers <= 1:
        results = []
        for index, job in enumerate(jobs):
            results.append(function(job))
            notify(index, results[-1])
        return results
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return _collect(pool, function, jobs, notify)


def _collect(executor: Executor, function: Callable[[Any], Any], jobs: Sequence[Any], notify: Callable[[int, Any], None]) -> list[Any]:
    futures = {executor.submit(function, job): index for index, job in enumerate(jobs)}
    results: list[Any] = [None] * len(jobs)
    try:
        for future in as_completed(futures):
            index = futures[future]
            results[index] = future.result()
            notify(index, results[index])
    except BaseException:
        for future in futures:
            future.cancel()  # Ctrl-C or a failed job: do not leave the rest queued
        raise
    return results


def _on_cluster(function: Callable[[Any], Any], jobs: Sequence[Any], address: str, notify: Callable[[int, Any], None]) -> list[Any]:
    try:
        from distributed import Client
    except ImportError:
        raise ClusterError("--scheduler needs the optional 'distributed' package: pip install -e '.[cluster]'") from None
    try:
        # Connection timeout: dask's own setting (distributed.comm.timeouts.connect), as for any Dask client.
        client = Client(address, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as error:
        raise ClusterError(f"cannot reach the Dask scheduler at {address}: {error}") from None
    with client:
        if not client.scheduler_info().get("workers"):
            print(f"waiting for a worker to join {address} (dask worker {address})", file=sys.stderr, flush=True)
            client.wait_for_workers(1)  # a study waits for its first worker rather than failing
        try:
            return _collect(client.get_executor(pure=False), function, jobs, notify)
        except (ModuleNotFoundError, ImportError) as error:
            raise ClusterError(f"a worker cannot run the study ({error}): install helideck on every worker machine") from None
