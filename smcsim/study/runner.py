"""Running a study: in this process, on local worker processes, or on a Dask cluster.

Every backend runs the same tasks (:func:`smcsim.study.core.run_task`) and returns the
same rows, sample by sample. Results reach the CSV as each task finishes (the whole file
rewritten atomically, its definition ``PATH.study.json`` beside it), and ``resume`` skips
the tasks whose rows are already there. Nothing is written before the first task's rows
exist: a study that fails before then (an unreachable scheduler, a bad option) leaves an
existing CSV as it was.

The Dask cluster ``dask_local`` starts (:mod:`smcsim.study.cluster`) binds its scheduler
and workers to 127.0.0.1 and serves no HTTP endpoint. Local worker processes end with
this process, however it ends (Linux: the parent-death signal).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from concurrent.futures import as_completed
from dataclasses import dataclass
from typing import Any

from smcsim._validate import check_backend
from smcsim.network import CONNECT_TIMEOUT_S
from smcsim.processes import spawn_pool, stop_pool
from smcsim.study import store
from smcsim.study.core import Study, Task, default_threads, run_task
from smcsim.study.vary import Design

__all__ = ["Outcome", "run_study"]


@dataclass
class Outcome:
    study: Study
    design: Design
    rows: list[dict[str, Any]]  # ordered by controller, then sample
    wall_s: float
    backend: str
    tasks_run: int


def _local(study: Study, tasks: list[Task], threads: int, design: Design) -> Iterator[tuple]:
    for task in tasks:
        yield task, run_task(study, task, threads, design)


def _processes(study: Study, tasks: list[Task], workers: int, threads: int) -> Iterator[tuple]:
    pool = spawn_pool(workers)
    try:
        futures = {pool.submit(run_task, study.to_json(), t, threads): t for t in tasks}
        for future in as_completed(futures):
            yield futures[future], future.result()
    finally:
        stop_pool(pool)


def _dask(
    study: Study,
    tasks: list[Task],
    scheduler: str | None,
    local: int | None,
    threads: int,
    connect_timeout: float,
) -> Iterator[tuple]:
    try:
        from distributed import as_completed as dask_completed

        from smcsim.study.cluster import connect
    except ImportError as err:  # pragma: no cover - a declared dependency
        raise ValueError(f"--scheduler/--dask-local need dask distributed ({err})") from None
    client, cluster = connect(scheduler, local, connect_timeout)
    try:
        definition = study.to_json()
        futures = [client.submit(run_task, definition, t, threads, pure=False) for t in tasks]
        owner = {f.key: t for f, t in zip(futures, tasks, strict=True)}
        for future in dask_completed(futures):
            yield owner[future.key], future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_study(
    study: Study,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    dask_local: int | None = None,
    threads: int | None = None,
    csv: str | None = None,
    resume: bool = False,
    on_task: Callable[[Task, list[dict[str, Any]], int, int], None] | None = None,
    design: Design | None = None,
    connect_timeout: float = CONNECT_TIMEOUT_S,
    on_note: Callable[[str], None] | None = None,
) -> Outcome:
    """Run every task of ``study`` not already in ``csv`` (with ``resume``).

    ``workers`` > 1 runs local worker processes; ``scheduler`` (``tcp://HOST:PORT``) an
    existing Dask cluster, waiting at most ``connect_timeout`` seconds for it to answer;
    ``dask_local`` a new loopback cluster of that many workers. ``on_task(task, rows,
    done, total)`` is called as each task finishes; ``on_note(text)`` with what a user
    should know before the run (a resume that starts fresh); ``design``:
    ``study.design()`` where the caller has it already. With ``resume``, a ``csv`` that is
    not this study's is refused (``ValueError``) and left as it is. Worker processes are
    spawned: in a script, call this under ``if __name__ == "__main__":``.
    """
    check_backend(workers, scheduler, dask_local, threads, connect_timeout)
    if resume and csv is None:
        raise ValueError("--resume needs --csv (the study's results so far)")
    design = design or study.design()  # every spec and name is checked before any run
    definition = study.to_json()
    tasks = study.tasks(design.size)
    done: dict[tuple[str, int], list[dict[str, Any]]] = {}
    if resume:
        by_task: dict[tuple[str, int], list[dict[str, Any]]] = {}
        earlier = store.read_rows(csv, definition)
        if earlier is None and on_note is not None:
            on_note(f"--resume: {csv} does not exist yet; starting the study afresh")
        for row in earlier or ():
            by_task.setdefault((row["controller"], row["sample"] // study.chunk), []).append(row)
        for t in tasks:
            rows = by_task.get((t.controller, t.chunk), [])
            want = min(study.chunk, design.size - t.chunk * study.chunk)
            if len(rows) == want:  # a chunk is written whole or not at all
                done[(t.controller, t.chunk)] = rows
    todo = [t for t in tasks if (t.controller, t.chunk) not in done]
    processes = max(1, min(workers, len(todo)))  # one process per task at the most
    threads = threads or default_threads(dask_local or (processes if scheduler is None else 1))
    if scheduler is not None or dask_local is not None:
        stream = _dask(study, todo, scheduler, dask_local, threads, connect_timeout)
        backend = f"dask {scheduler}" if scheduler else f"dask LocalCluster x{dask_local}"
    elif workers > 1:
        stream = _processes(study, todo, processes, threads)
        backend = f"{processes} local process{'es' if processes > 1 else ''}"
        if processes < workers:
            backend += f" (--workers {workers}, but only {len(todo)} tasks)"
    else:
        stream = _local(study, todo, threads, design)
        backend = "this process"
    order = {name: k for k, name in enumerate(study.controllers)}
    start = time.perf_counter()
    ran = 0

    def ordered() -> list[dict[str, Any]]:
        keys = sorted(done, key=lambda key: (order[key[0]], key[1]))
        return [row for key in keys for row in done[key]]

    for task, rows in stream:
        done[(task.controller, task.chunk)] = rows
        ran += 1
        if csv is not None:
            # rows first: a kill between the two leaves rows that a resume refuses (the
            # definition beside them is the earlier study's or none), never rows it misreads
            store.write_rows(csv, ordered())
            if ran == 1:
                store.write_definition(csv, definition)
        if on_task is not None:
            on_task(task, rows, len(done), len(tasks))
    return Outcome(study, design, ordered(), time.perf_counter() - start, backend, ran)
