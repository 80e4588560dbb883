"""Threads for compiled kernels that release the GIL: a process-wide pool, the budget of
threads the work of this context may use, and blocks of runs stepped side by side.

A study's task gives its engine ``threads`` threads (the workers share the CPUs); it
runs its closed loop under :func:`budget` of the same number, so the controller's own
compiled work (the swing-up planner's) shares them too, and nothing else changes."""

from __future__ import annotations

import contextlib
import contextvars
import itertools
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor, wait

import numpy as np

__all__ = ["available", "blocks", "budget", "pool", "run_blocks"]

_POOLS: dict[int, ThreadPoolExecutor] = {}
_POOLS_LOCK = threading.Lock()
# the threads the work of this context may use (0: one per CPU)
_BUDGET: contextvars.ContextVar[int] = contextvars.ContextVar("smcsim_threads", default=0)


def _forget_pools() -> None:
    """In a forked child, which has none of its parent's threads: start afresh."""
    global _POOLS_LOCK
    _POOLS_LOCK = threading.Lock()
    _POOLS.clear()


os.register_at_fork(after_in_child=_forget_pools)


def pool(workers: int) -> ThreadPoolExecutor:
    """A process-wide pool of ``workers`` threads, kept for the next call (starting
    threads for each call of a tuning run cost more than its short runs)."""
    with _POOLS_LOCK:
        if workers not in _POOLS:
            _POOLS[workers] = ThreadPoolExecutor(workers, thread_name_prefix="smcsim-loop")
        return _POOLS[workers]


@contextlib.contextmanager
def budget(threads: int) -> Iterator[None]:
    """Within the block, :func:`available` is ``threads`` (0: one per CPU)."""
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 0:
        raise ValueError(f"threads must be a whole number >= 0 (0: one per CPU), got {threads!r}")
    token = _BUDGET.set(int(threads))
    try:
        yield
    finally:
        _BUDGET.reset(token)


def available() -> int:
    """The threads the work of this context may use: its :func:`budget`, else one per CPU."""
    return _BUDGET.get() or os.cpu_count() or 1


def blocks(n: int, threads: int | None = None) -> list[tuple[int, int]]:
    """``n`` runs as at most ``threads`` (default :func:`available`) contiguous blocks
    ``(start, stop)`` of nearly equal size; none for no runs."""
    count = min(available() if threads is None else threads, n)
    edges = np.linspace(0, n, count + 1).astype(int) if count else np.zeros(1, dtype=int)
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges)]


def run_blocks(
    work: Callable[[int, int], None], spans: list[tuple[int, int]], workers: int | None = None
) -> None:
    """``work(start, stop)`` for each block, the calling thread running the first and the
    :func:`pool` of ``workers`` threads (default: one per other block) the others; returns
    once every block is done, raising the first error."""
    if not spans:
        return
    others = spans[1:]
    size = workers or len(others)
    jobs = [pool(size).submit(work, a, b) for a, b in others] if others else []
    try:
        work(*spans[0])
    finally:
        if jobs:
            wait(jobs)  # no block outlives the call
    for job in jobs:
        job.result()
