"""Speed of ``smcsim benchmark`` on each backend, measured in one run.

The same benchmark (``tank-leak``, laws ``pid-smc`` and ``lqr``, MPSO 10 x 10, one seed, 2
robust-tuning plants, 50 held-out plants, no effort sweep) in this process, on 2 local
worker processes and on a 2-worker Dask LocalCluster, interleaved ``--repeats`` times
with the fastest kept: the wall times, their ratios to 2 local processes (the cluster's
target: within 1.25x of them) and whether every unit's gains, costs and metrics are
identical to this process's. Each backend shares out every iteration's population, so
``N`` workers can at best divide the tuning time by ``N`` where each has a core of its
own; on this 2-core machine this process already steps the engine's batch on both cores.

``--json PATH`` writes the table for ``benchmarks/render_results.py``
(``docs/results/benchmark_backends.json``). Run it with nothing else on the machine.

Usage: ``python benchmarks/benchmark_backends.py [--repeats 2] [--json PATH]`` (about 5
minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from smcsim.io import atomic_write_json
from smcsim.tuning.benchmark import Budget, run_benchmark
from smcsim.tuning.parallel import Backend

COMMAND = "python benchmarks/benchmark_backends.py --json docs/results/benchmark_backends.json"
TASK, LAWS = "tank-leak", ("pid-smc", "lqr")
BUDGET = Budget(particles=10, iters=10, seeds=1, samples=2, holdout=50, sweep=())
BACKENDS = {
    "this process": Backend(),
    "2 local processes": Backend(workers=2),
    "Dask LocalCluster, 2 workers": Backend(dask_local=2),
}


def _without_walls(report: dict[str, Any]) -> list[dict[str, Any]]:
    return [{k: v for k, v in unit.items() if k != "wall_s"} for unit in report["results"]]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--json", metavar="PATH")
    args = p.parse_args()
    if not 1 <= args.repeats <= 10:
        p.error(f"--repeats must lie in [1, 10], got {args.repeats}")
    walls: dict[str, float] = {}
    units: dict[str, list[dict[str, Any]]] = {}
    for repeat in range(args.repeats):
        for label, backend in BACKENDS.items():
            t0 = time.perf_counter()
            report = run_benchmark(TASK, laws=LAWS, budget=BUDGET, backend=backend)
            wall = time.perf_counter() - t0
            walls[label] = min(walls.get(label, wall), wall)
            units[label] = _without_walls(report)
            print(f"repeat {repeat + 1}, {label}: {wall:.1f} s", flush=True)
    base = walls["2 local processes"]
    rows = [
        [
            label,
            f"{walls[label]:.1f} s",
            f"{walls[label] / base:.2f}",
            "yes" if units[label] == units["this process"] else "no",
        ]
        for label in BACKENDS
    ]
    table = {
        "columns": [
            f"backend (benchmark {TASK}, {', '.join(LAWS)}; MPSO {BUDGET.particles} x "
            f"{BUDGET.iters}, 1 seed, {BUDGET.samples} robust plants, {BUDGET.holdout} "
            f"held out; fastest of {args.repeats})",
            "wall time",
            "/ 2 local processes",
            "results identical to this process",
        ],
        "rows": rows,
    }
    ratio = walls["Dask LocalCluster, 2 workers"] / base
    values = {"cluster_ratio": f"{ratio:.2f}"}
    print()
    for row in [table["columns"], *rows]:
        print("  " + " | ".join(row))
    if args.json:
        atomic_write_json(
            args.json, {"command": COMMAND, "tables": {"backends": table}, "values": values}
        )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
