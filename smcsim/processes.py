"""How processes end: child processes that end with their parent, however the parent ends
(SIGKILL included), and pools of them that shut down without waiting for ever.

On Linux a child asks the kernel for a signal when its parent dies (``PR_SET_PDEATHSIG``);
it checks once afterwards that the parent is still the one that started it, since a
parent that died before the request would never send it. Elsewhere nothing is requested.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor

__all__ = ["die_with_parent", "spawn_pool", "stop_pool"]

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int | None = None) -> None:  # pragma: no cover - in a child
    """Call in a child process: it gets SIGTERM when its parent dies.

    ``parent_pid``: the parent's pid as the parent saw it; a child whose parent is already
    gone exits at once.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        return
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)


def spawn_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes (no MuJoCo threads forked) that end with
    this process, however it ends."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=die_with_parent,
        initargs=(os.getpid(),),
    )


def stop_pool(pool: ProcessPoolExecutor, grace_s: float = 10.0) -> None:
    """Shut a pool down: its workers leave once they see the shutdown; one that has not
    within ``grace_s`` is killed (a worker killed while it held the task queue's lock leaves
    the others waiting on it for ever)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + grace_s
    for p in processes:
        p.join(timeout=max(0.0, deadline - time.monotonic()))
    for p in processes:
        if p.is_alive():
            p.kill()
            p.join(timeout=grace_s)
