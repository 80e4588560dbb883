"""How long the benchmark's full protocol takes on this machine, estimated from real units.

For each task and each of its laws, one unit of each kind runs at the paper's population
and ``--iters`` iterations, as ``smcsim benchmark`` runs it (the cart-pole tasks tuned on
the twin and judged on MuJoCo): a nominal tuning without its held-out judging (a sweep or
sensitivity unit), one with it, and a robust tuning with it. The tuning's share of each
is scaled to the protocol's 90 iterations, by the ratio that one real 50 x 90 unit of the
task's first law gives against its short one (nominal and robust), the judging's share
kept, and the units summed as the protocol counts them
(``smcsim.tuning.benchmark.units``: per law its defaults, 5 seeds nominal and robust, then
the sweep and the sensitivity), then over the tasks.

``--json PATH`` writes the figures for ``benchmarks/render_results.py``
(``docs/results/protocol_time.json``). Run it with nothing else on the machine.

Usage: ``python benchmarks/protocol_time.py [--iters N] [--tasks T,T] [--json PATH]``
"""

from __future__ import annotations

import argparse
import time

from smcsim.io import atomic_write_json
from smcsim.tuning import benchmark as bm
from smcsim.tuning.parallel import Backend, Connection

COMMAND = "python benchmarks/protocol_time.py --json docs/results/protocol_time.json"


def _timed(task, law, mode, weight, budget, connection, plant) -> float:
    t0 = time.perf_counter()
    bm.run_unit(task, law, mode, 0, weight, 10.0 if weight else 1.0, budget, connection, plant)
    return time.perf_counter() - t0


def task_estimate(name: str, iters: int, connection: Connection) -> dict:
    """The full protocol's estimated seconds on task ``name``, per law and in all."""
    task = bm.TASKS[name]
    plant = "twin" if name.startswith("cartpole") else "mujoco"
    budget = bm.Budget(particles=50, iters=iters, seeds=1)
    full = bm.Budget()
    laws = bm.applicable(task)
    long = bm.Budget(particles=50, iters=full.iters, seeds=1)
    first = laws[0]
    _timed(task, first, "defaults", "", budget, connection, plant)  # compiles
    ratio = {}
    for mode in ("nominal", "robust"):
        short = _timed(task, first, mode, "effort", budget, connection, plant)
        ratio[mode] = _timed(task, first, mode, "effort", long, connection, plant) / short
    print(f"{name}: a 50 x 90 unit / a 50 x {iters} one: {ratio}", flush=True)
    per_law = {}
    for law in laws:
        _timed(task, law, "defaults", "", budget, connection, plant)  # compiles
        judge = _timed(task, law, "defaults", "", budget, connection, plant)
        bare = _timed(task, law, "nominal", "effort", budget, connection, plant)
        judged = _timed(task, law, "nominal", "", budget, connection, plant)
        robust = _timed(task, law, "robust", "effort", budget, connection, plant)
        judging = max(judged - bare, 0.0)
        nominal_tune = bare * ratio["nominal"]
        robust_tune = robust * ratio["robust"]
        seconds = 0.0
        for _, mode, _, weight, _ in bm.units([law], full, tuple(task.weights)):
            if mode == "defaults":
                seconds += judge
            elif mode == "nominal":
                seconds += nominal_tune + (0.0 if weight else judging)
            else:
                seconds += robust_tune + judging
        per_law[law] = {
            "judging_s": judging,
            "nominal_tune_s": nominal_tune,
            "robust_tune_s": robust_tune,
            "protocol_s": seconds,
        }
        print(
            f"{name:22s} {law:24s} judging {judging:5.1f} s, 50 x 90 nominal "
            f"{nominal_tune:6.1f} s, robust {robust_tune:6.1f} s: {seconds / 60:5.1f} min",
            flush=True,
        )
    total = sum(v["protocol_s"] for v in per_law.values())
    return {"ratio": ratio, "laws": per_law, "protocol_s": total}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iters", type=int, default=10, help="iterations a measured unit runs")
    parser.add_argument("--tasks", default=",".join(bm.TASKS), help="comma-separated tasks")
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    tasks = [t for t in args.tasks.split(",") if t]
    unknown = [t for t in tasks if t not in bm.TASKS]
    if unknown or not 1 <= args.iters <= 90:
        parser.error(f"tasks must be among {', '.join(bm.TASKS)}; --iters in [1, 90]")
    with Connection(Backend()) as connection:
        estimates = {name: task_estimate(name, args.iters, connection) for name in tasks}
    total = sum(e["protocol_s"] for e in estimates.values()) / 60
    print(f"the full protocol of {len(tasks)} tasks: {total:.0f} min")
    if args.json:
        rows = [
            [
                name,
                f"{max(v['judging_s'] for v in e['laws'].values()):.1f} s",
                f"{max(v['nominal_tune_s'] for v in e['laws'].values()):.0f} s",
                f"{max(v['robust_tune_s'] for v in e['laws'].values()):.0f} s",
                f"{e['protocol_s'] / 60:.0f} min",
            ]
            for name, e in estimates.items()
        ]
        rows.append(["all", "", "", "", f"{total:.0f} min"])
        columns = [
            f"task (units measured at 50 x {args.iters}, 7 laws or those that apply)",
            "judging a gain set (slowest law)",
            "a nominal 50 x 90 tuning (slowest law)",
            "a robust 50 x 90 tuning (slowest law)",
            "the full protocol, estimated",
        ]
        atomic_write_json(
            args.json,
            {
                "command": COMMAND,
                "tables": {"protocol": {"columns": columns, "rows": rows}},
                "values": {
                    "protocol.total_min": f"{total:.0f}",
                    **{
                        f"protocol.{n}.min": f"{e['protocol_s'] / 60:.0f}"
                        for n, e in estimates.items()
                    },
                },
                "estimates": estimates,
            },
        )


if __name__ == "__main__":
    main()
