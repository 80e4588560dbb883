"""Running a study: in this process, on local worker processes, or on a Dask cluster.

Every backend runs the same tasks (:func:`smcsim.study.core.run_task`) and returns the
same rows, sample by sample. Results reach the CSV as each task finishes (the whole file
rewritten atomically), and ``resume`` skips the tasks whose rows are already there.
A Dask ``LocalCluster`` started here binds its scheduler and workers to 127.0.0.1 and
starts no dashboard.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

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
    context = multiprocessing.get_context("spawn")  # no MuJoCo threads forked
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
    try:
        futures = {pool.submit(run_task, study.to_json(), t, threads): t for t in tasks}
        for future in as_completed(futures):
            yield futures[future], future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(
    study: Study, tasks: list[Task], scheduler: str | None, local: int | None, threads: int
) -> Iterator[tuple]:
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
    except ImportError as err:  # pragma: no cover - a declared dependency
        raise ValueError(f"--scheduler/--dask-local need dask distributed ({err})") from None
    cluster = None
    if local is not None:
        cluster = LocalCluster(
            n_workers=local, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=40,
        )  # fmt: skip
    try:
        client = Client(cluster if cluster is not None else scheduler, timeout=30)
    except OSError as err:
        if cluster is not None:
            cluster.close()
        raise ValueError(f"--scheduler {scheduler}: cannot connect ({err})") from None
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
) -> Outcome:
    """Run every task of ``study`` not already in ``csv`` (with ``resume``).

    ``workers`` > 1 runs local worker processes; ``scheduler`` (``tcp://HOST:PORT``) an
    existing Dask cluster; ``dask_local`` a new loopback ``LocalCluster`` of that many
    workers. ``on_task(task, rows, done, total)`` is called as each task finishes;
    ``design``: ``study.design()`` where the caller has it already. Worker
    processes are spawned: in a script, call this under ``if __name__ == "__main__":``.
    """
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"--workers must be a whole number >= 1, got {workers}")
    if scheduler is not None and dask_local is not None:
        raise ValueError("give --scheduler or --dask-local, not both")
    if dask_local is not None and not 1 <= dask_local <= 256:
        raise ValueError(f"--dask-local must be 1..256 workers, got {dask_local}")
    if resume and csv is None:
        raise ValueError("--resume needs --csv (the study's results so far)")
    design = design or study.design()  # every spec and name is checked before any run
    parallel = dask_local or (workers if scheduler is None else 1)
    threads = threads or default_threads(parallel)
    definition = study.to_json()
    tasks = study.tasks(design.size)
    done: dict[tuple[str, int], list[dict[str, Any]]] = {}
    if resume:
        by_task: dict[tuple[str, int], list[dict[str, Any]]] = {}
        for row in store.read_rows(csv, definition):
            by_task.setdefault((row["controller"], row["sample"] // study.chunk), []).append(row)
        for t in tasks:
            rows = by_task.get((t.controller, t.chunk), [])
            want = min(study.chunk, design.size - t.chunk * study.chunk)
            if len(rows) == want:  # a chunk is written whole or not at all
                done[(t.controller, t.chunk)] = rows
    if csv is not None:
        store.write_definition(csv, definition)
        if not resume:
            store.write_rows(csv, [])  # an earlier study's rows go now, not at the first chunk
    todo = [t for t in tasks if (t.controller, t.chunk) not in done]
    if scheduler is not None or dask_local is not None:
        stream = _dask(study, todo, scheduler, dask_local, threads)
        backend = f"dask {scheduler}" if scheduler else f"dask LocalCluster x{dask_local}"
    elif workers > 1:
        stream = _processes(study, todo, workers, threads)
        backend = f"{workers} local processes"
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
            store.write_rows(csv, ordered())
        if on_task is not None:
            on_task(task, rows, len(done), len(tasks))
    return Outcome(study, design, ordered(), time.perf_counter() - start, backend, ran)
