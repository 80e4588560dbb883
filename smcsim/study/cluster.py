"""The Dask cluster ``--dask-local N`` starts: loopback only, and no HTTP endpoints.

Dask's scheduler and workers each start an HTTP server (the dashboard, ``/health``,
``/metrics``, the workers page) even with the dashboard turned off; on a shared machine
that is a port anyone on it can read. The scheduler and workers here skip it, so the
cluster listens only on its own communication ports (scheduler, nannies, workers), all
on 127.0.0.1. The workers run without Dask's sampling profiler (:data:`WORKER_CONFIG`).
Worker processes are spawned by their nannies, which end them with the cluster.
"""

from __future__ import annotations

from typing import Any

import dask
from distributed import Nanny, Scheduler, SpecCluster, Worker

__all__ = ["connect", "local_cluster"]

LOOPBACK = "127.0.0.1"
# logging.CRITICAL: the cluster's own chatter (a worker's heartbeat that meets a scheduler
# already closed at shutdown) stays off the terminal; a task's error reaches the client
QUIET_LOGS = 50
# the workers' statistical profiler samples every thread's stack every 10 ms, which the
# engine's Python-stepped loops pay for in time and nobody reads here: it is off
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}


class _NoHttpScheduler(Scheduler):
    """A scheduler without an HTTP server."""

    def start_http_server(self, *args: Any, **kwargs: Any) -> None:
        return None


class _NoHttpWorker(Worker):
    """A worker without an HTTP server."""

    def start_http_server(self, *args: Any, **kwargs: Any) -> None:
        return None


def local_cluster(workers: int, *, threads_per_worker: int = 1) -> SpecCluster:
    """A cluster of ``workers`` worker processes on 127.0.0.1 with no HTTP endpoint."""
    scheduler = {
        "cls": _NoHttpScheduler,
        "options": {"host": LOOPBACK, "dashboard": False, "dashboard_address": None},
    }
    worker = {
        "cls": Nanny,
        "options": {
            "host": LOOPBACK,
            "nthreads": threads_per_worker,
            "worker_class": _NoHttpWorker,
            "dashboard": False,
            "dashboard_address": None,
            "silence_logs": QUIET_LOGS,
        },
    }
    # a nanny hands its worker the configuration it was made with
    with dask.config.set(WORKER_CONFIG):
        return SpecCluster(
            scheduler=scheduler,
            workers={k: worker for k in range(workers)},
            worker=worker,
            silence_logs=QUIET_LOGS,
        )


def connect(scheduler: str | None, local: int | None, timeout: float) -> tuple[Any, Any]:
    """A Dask client of the ``scheduler`` at its address, or of a new loopback cluster of
    ``local`` workers: ``(client, cluster or None)``. One that does not answer within
    ``timeout`` s, or a cluster that does not start, is a one-line ``ValueError``."""
    from distributed import Client

    cluster = local_cluster(local) if local is not None else None
    try:
        return Client(cluster if cluster is not None else scheduler, timeout=timeout), cluster
    except OSError as err:
        if cluster is not None:
            cluster.close()
            raise ValueError(f"--dask-local: the local cluster did not start ({err})") from None
        raise ValueError(
            f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s "
            "(--connect-timeout to wait longer)"
        ) from None
