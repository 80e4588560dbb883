"""Scoring a population on several workers: local processes or a Dask cluster.

A tuning problem is plain data (:meth:`TuningProblem.definition`), so a worker rebuilds
it once and scores any block of points on its own. Each iteration's population is split
into contiguous blocks of points, each block with every one of its points' cases (the
plants of a robust run): a point's runs stay together, so the cost cap sees the whole
risk of the point and stays exact, and a point's cost does not depend on the points
beside it (common random numbers, one noise stream per case), so every backend returns
the costs of the local run bit for bit. Blocks are few (two per worker), so that the
task overhead stays small against the engine calls.

A worker process that dies (killed, out of memory) is replaced and its blocks run again,
up to :data:`RETRIES` times an iteration; a Dask cluster reschedules the tasks of a lost
worker itself (its ``allowed-failures``). Local worker processes end with this process,
however it ends (Linux: the parent-death signal); the cluster ``dask_local`` starts binds
to 127.0.0.1 and serves no HTTP endpoint (:mod:`smcsim.study.cluster`).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

import numpy as np

from smcsim._validate import check_backend
from smcsim.network import CONNECT_TIMEOUT_S
from smcsim.processes import spawn_pool, stop_pool
from smcsim.study.core import default_threads
from smcsim.tuning.problem import TuningProblem

__all__ = ["RETRIES", "Backend", "Connection", "Evaluator", "score_block"]

RETRIES = 3  # times an iteration's blocks are run again after a worker process died
BLOCKS_PER_WORKER = 2
COUNTERS = ("evaluations", "stopped_points", "periods_simulated", "periods_started")


@dataclass(frozen=True)
class Backend:
    """Where a tuning run scores its populations: this process (``workers=1``), local
    worker processes (``workers > 1``), an existing Dask ``scheduler``
    (``tcp://HOST:PORT``) or a new loopback cluster of ``dask_local`` workers.
    ``threads``: engine threads per worker (default: the CPUs shared out)."""

    workers: int = 1
    scheduler: str | None = None
    dask_local: int | None = None
    connect_timeout: float = CONNECT_TIMEOUT_S
    threads: int | None = None

    def __post_init__(self) -> None:
        check_backend(
            self.workers, self.scheduler, self.dask_local, self.threads, self.connect_timeout
        )

    @property
    def parallel(self) -> bool:
        return self.workers > 1 or self.scheduler is not None or self.dask_local is not None

    def describe(self) -> str:
        if self.scheduler is not None:
            return f"dask {self.scheduler}"
        if self.dask_local is not None:
            return f"dask LocalCluster x{self.dask_local}"
        if self.workers > 1:
            return f"{self.workers} local processes"
        return "this process"


@functools.lru_cache(maxsize=4)
def _problem_of(definition: str) -> TuningProblem:
    """A tuning problem, built once per worker process rather than once per block."""
    return TuningProblem.from_definition(json.loads(definition))


def score_block(
    definition: str, values: np.ndarray, bound: np.ndarray | None, threads: int = 0
) -> tuple[np.ndarray, dict[str, int]]:
    """The costs of gain rows ``values`` on the problem ``definition`` (its JSON) and what
    scoring them added to the problem's counters."""
    problem = _problem_of(definition)
    problem.threads = threads
    before = {k: getattr(problem, k) for k in COUNTERS}
    costs = problem.score(values, bound=bound)
    return costs, {k: getattr(problem, k) - before[k] for k in COUNTERS}


def _blocks(n: int, workers: int) -> list[np.ndarray]:
    parts = max(1, min(n, BLOCKS_PER_WORKER * workers))
    return [b for b in np.array_split(np.arange(n), parts) if b.size]


class Connection:
    """The workers of a backend: local processes, or a client of a Dask cluster (and the
    cluster itself for ``dask_local``), started on entry and ended on exit.

    One connection serves any number of problems in turn (a worker rebuilds each problem
    from its definition), so a run of many tunings (:mod:`smcsim.tuning.benchmark`)
    starts its workers once. Opening it is where an unreachable scheduler is an error,
    before any work.
    """

    def __init__(self, backend: Backend | None = None) -> None:
        self.backend = backend or Backend()
        self.pool: ProcessPoolExecutor | None = None
        self.client: Any = None
        self.cluster: Any = None
        b = self.backend
        self.threads = b.threads or default_threads(b.dask_local or b.workers)

    @property
    def workers(self) -> int:
        b = self.backend
        if b.dask_local is not None:
            return b.dask_local
        if b.scheduler is not None:
            return max(1, len(self.client.scheduler_info().get("workers", {})))
        return b.workers

    def __enter__(self) -> Connection:
        b = self.backend
        if b.scheduler is not None or b.dask_local is not None:
            from smcsim.study.cluster import connect

            self.client, self.cluster = connect(b.scheduler, b.dask_local, b.connect_timeout)
        elif b.workers > 1:
            self.pool = spawn_pool(b.workers)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def respawn(self) -> None:
        """A new pool of local processes in place of one a dead worker broke."""
        if self.pool is not None:
            stop_pool(self.pool)
        self.pool = spawn_pool(self.backend.workers)

    def close(self) -> None:
        if self.pool is not None:
            stop_pool(self.pool)
            self.pool = None
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None


class Evaluator:
    """A problem's cost on a backend: ``evaluator(values, bound)`` scores gain rows as
    ``problem.score`` does (and adds to its counters). Use as a context manager: the
    workers and any cluster it started end with it; given an open ``connection``, it
    scores on that one's workers and leaves them running."""

    def __init__(
        self,
        problem: TuningProblem,
        backend: Backend | None = None,
        connection: Connection | None = None,
    ) -> None:
        self.problem = problem
        self.backend = connection.backend if connection is not None else backend or Backend()
        if connection is not None and backend is not None and backend != connection.backend:
            raise ValueError("backend and connection disagree: give one of them")
        self.retried = 0  # blocks run again after a worker process died
        self._given = connection
        self._conn: Connection | None = connection
        self._definition = json.dumps(problem.definition(), sort_keys=True)

    @property
    def workers(self) -> int:
        assert self._conn is not None
        return self._conn.workers

    @property
    def threads(self) -> int:
        assert self._conn is not None
        return self._conn.threads

    def __enter__(self) -> Evaluator:
        if self._conn is None:
            self._conn = Connection(self.backend).__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._conn is not None and self._conn is not self._given:
            self._conn.close()
        self._conn = self._given

    @property
    def scheduler_address(self) -> str | None:
        """The Dask scheduler's address while one is in use (``None`` otherwise)."""
        client = None if self._conn is None else self._conn.client
        return None if client is None else client.scheduler.address

    def __call__(self, values: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
        values = np.atleast_2d(np.asarray(values, dtype=np.float64))
        if not self.backend.parallel:
            return self.problem.score(values, bound=bound)
        blocks = _blocks(values.shape[0], self.workers)
        bounds = [None if bound is None else np.asarray(bound)[b] for b in blocks]
        assert self._conn is not None, "use the evaluator as a context manager"
        run = self._run_dask if self._conn.client is not None else self._run_pool
        results = run([values[b] for b in blocks], bounds)
        out = np.empty(values.shape[0])
        for b, (costs, counters) in zip(blocks, results, strict=True):
            out[b] = costs
            for key, delta in counters.items():
                setattr(self.problem, key, getattr(self.problem, key) + delta)
        return out

    def _run_pool(self, parts: list[np.ndarray], bounds: list) -> list[tuple]:
        results: list[tuple | None] = [None] * len(parts)
        conn = self._conn
        assert conn is not None
        for _ in range(RETRIES + 1):
            assert conn.pool is not None
            futures = {}
            try:
                for k, r in enumerate(results):
                    if r is None:
                        futures[k] = conn.pool.submit(
                            score_block, self._definition, parts[k], bounds[k], self.threads
                        )
            except BrokenProcessPool:  # a worker died before every block was handed out
                pass
            for k, future in futures.items():
                try:
                    results[k] = future.result()
                except BrokenProcessPool:
                    pass
            lost = sum(r is None for r in results)
            if not lost:
                return results  # type: ignore[return-value]
            self.retried += lost
            conn.respawn()
        raise ChildProcessError(
            f"a worker process died {RETRIES + 1} times while scoring one iteration; "
            "the run's checkpoint holds every iteration before it"
        )

    def _run_dask(self, parts: list[np.ndarray], bounds: list) -> list[tuple]:
        client = self._conn.client
        futures = [
            client.submit(score_block, self._definition, part, bound, self.threads, pure=False)
            for part, bound in zip(parts, bounds, strict=True)
        ]
        return client.gather(futures)


def make_cost(
    evaluator: Evaluator,
) -> Callable[[np.ndarray, np.ndarray | None], np.ndarray]:
    """The optimiser's cost over the evaluator: optimiser points to gain values first."""
    space = evaluator.problem.space

    def cost(z: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
        return evaluator(space.values(np.asarray(z, dtype=np.float64)), bound)

    return cost
