"""
Where the sweep's runs execute (DESIGN 21): this process, local processes, or a Dask cluster.

Every executor returns the results in the jobs' order, whatever order they finish in, and
calls ``on_done(n)`` with the number finished so far. A run's result is a function of its
job alone, so the executor and the number of workers do not change it.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
from typing import Any, Callable, List, Optional, Sequence

import distributed

__all__ = ['run_serial', 'run_local', 'run_dask', 'execute']

OnDone = Callable[[int], None]


def run_serial(fn: Callable[[Any], Any], jobs: Sequence[Any], on_done: OnDone) -> List[Any]:
    """Run the jobs one after the other in this process."""
    out = []
    for job in jobs:
        out.append(fn(job))
        on_done(len(out))
    return out


def run_local(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int,
              on_done: OnDone) -> List[Any]:
    """
    Run the jobs on ``workers`` local processes (forked where the platform can).

    Each worker imports the package once and keeps it for all the jobs it is given.
    """
    ctx = mp.get_context('fork' if 'fork' in mp.get_all_start_methods() else 'spawn')
    out: List[Any] = [None] * len(jobs)
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
        try:
            for n, fut in enumerate(cf.as_completed(futures), start=1):
                out[futures[fut]] = fut.result()
                on_done(n)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return out


def run_dask(fn: Callable[[Any], Any], jobs: Sequence[Any], address: str,
             on_done: OnDone) -> List[Any]:
    """
    Run the jobs on the Dask distributed cluster whose scheduler is at ``address``.

    The workers need this package installed (the same version); the jobs carry the scenario.
    """
    out: List[Any] = [None] * len(jobs)
    with distributed.Client(address, timeout='30s') as client:
        futures = client.map(fn, list(jobs), pure=False)
        where = {f.key: i for i, f in enumerate(futures)}
        try:
            for n, fut in enumerate(distributed.as_completed(futures), start=1):
                out[where[fut.key]] = fut.result()
                on_done(n)
        except BaseException:
            client.cancel(futures)
            raise
    return out


def execute(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int,
            scheduler: Optional[str], on_done: OnDone) -> List[Any]:
    """Run on the cluster at ``scheduler`` if given, else on ``workers`` local processes."""
    if scheduler:
        return run_dask(fn, jobs, scheduler, on_done)
    if workers <= 1 or len(jobs) <= 1:
        return run_serial(fn, jobs, on_done)
    return run_local(fn, jobs, min(workers, len(jobs)), on_done)
