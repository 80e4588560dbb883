"""The Dask cluster ``--dask-local N`` starts: loopback only, and no HTTP endpoints.

Dask's scheduler and workers each start an HTTP server (the dashboard, ``/health``,
``/metrics``, the workers page) even with the dashboard turned off; on a shared machine
that is a port anyone on it can read. The scheduler and workers here skip it, so the
cluster listens only on its own communication ports (scheduler, nannies, workers), all
on 127.0.0.1. Worker processes are spawned by their nannies, which end them with the
cluster.
"""

from __future__ import annotations

from typing import Any

from distributed import Nanny, Scheduler, SpecCluster, Worker

__all__ = ["local_cluster"]

LOOPBACK = "127.0.0.1"
QUIET_LOGS = 40  # logging.ERROR: the cluster's own chatter stays off the terminal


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
    return SpecCluster(
        scheduler=scheduler,
        workers={k: worker for k in range(workers)},
        worker=worker,
        silence_logs=QUIET_LOGS,
    )
