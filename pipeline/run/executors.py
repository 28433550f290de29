"""Executors: how the per-sequence units of work of an experiment are run on one machine.

Each takes a picklable function of one item and calls ``on_done`` with each
result as it arrives (in completion order). Engines that run on many machines
(Snakemake, workflows/Snakefile) call ``pipeline run-sequence`` instead.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Iterable


def serial(fn: Callable[[Any], Any], items: Iterable[Any], on_done: Callable[[Any], Any]) -> None:
    """One item after the other in this process."""
    for item in items:
        on_done(fn(item))


def processes(fn: Callable[[Any], Any], items: Iterable[Any], on_done: Callable[[Any], Any], *, jobs: int) -> None:
    """Up to ``jobs`` items at once in worker processes.

    On an interrupt the items not yet started are cancelled; the ones running
    finish or are interrupted with the rest of the process group (Ctrl-C), and
    either way write complete outputs or none.
    """
    pool = ProcessPoolExecutor(max_workers=jobs)
    try:
        futures = [pool.submit(fn, item) for item in items]
        for future in as_completed(futures):
            on_done(future.result())
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
