"""The tank task at a coarser sampling: the benchmark's verdict on ``tank-leak`` at the
paper's 0.01 s and at 0.1 s (ours), on the same reduced budget, measured in one run.

The tank's 1200 s runs are 120 000 control periods at 0.01 s, most of the full protocol's
time (``benchmarks/protocol_time.py``), while its time constants are hundreds of seconds.
This script shows what sampling every law at 0.1 s changes: per law and gain set, the
nominal ISE, the steady TV and the held-out success at each sampling, the laws' order by
tuned cost, and the wall time of each benchmark.

``--json PATH`` writes the figures for ``benchmarks/render_results.py``
(``docs/results/tank_sampling.json``). Run it with nothing else on the machine.

Usage: ``python benchmarks/tank_sampling.py [--json PATH]``
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from smcsim.io import atomic_write_json
from smcsim.tuning import benchmark as bm

COMMAND = "python benchmarks/tank_sampling.py --json docs/results/tank_sampling.json"
# the docs' reduced budget (docs/benchmark.md)
BUDGET = bm.Budget(particles=10, iters=10, seeds=2, samples=2, holdout=50, sweep=(0.0, 10.0))
COARSE = "tank-leak-0.1s"


def _run(name: str) -> tuple[dict, float]:
    t0 = time.perf_counter()
    report = bm.run_benchmark(name, budget=BUDGET)
    return report, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    task = bm.TASKS["tank-leak"]
    bm.TASKS[COARSE] = dataclasses.replace(
        task, overrides={**task.overrides, "control_period": 0.1, "physics_step": 0.1}
    )
    reports = {}
    walls = {}
    for label, name in (("0.01 s", "tank-leak"), ("0.1 s", COARSE)):
        reports[label], walls[label] = _run(name)
        print(f"{label}: {walls[label]:.0f} s", flush=True)
    fine, coarse = reports["0.01 s"]["values"], reports["0.1 s"]["values"]
    laws = reports["0.01 s"]["laws"]
    rows = []
    figures = {}
    same_success = True
    ise_gap = 0.0
    for law in laws:
        key = law.replace("/", "-")
        for mode in ("defaults", "nominal", "robust"):
            k = f"{key}.{mode}"
            same_success &= fine[f"{k}.held_out"] == coarse[f"{k}.held_out"]
            a, b = float(fine[f"{k}.ise"]), float(coarse[f"{k}.ise"])
            if mode != "defaults":
                ise_gap = max(ise_gap, abs(b - a) / a)
            for name in ("ise", "tv", "held_out"):
                figures[f"{k}.{name}.fine"] = fine[f"{k}.{name}"]
                figures[f"{k}.{name}.coarse"] = coarse[f"{k}.{name}"]
            rows.append(
                [
                    f"`{law}`",
                    mode,
                    f"{fine[f'{k}.ise']} / {coarse[f'{k}.ise']}",
                    f"{fine[f'{k}.tv']} / {coarse[f'{k}.tv']}",
                    f"{fine[f'{k}.held_out']} / {coarse[f'{k}.held_out']}",
                ]
            )
    order = {label: r["values"]["sensitivity.base.order"] for label, r in reports.items()}
    for label in reports:
        print(f"order by tuned cost at {label}: {order[label]}")
    print(f"held-out success the same everywhere: {same_success}; tuned ISE within {ise_gap:.1%}")
    if args.json:
        columns = [
            "law",
            "gains",
            "nominal ISE, cm² s (0.01 s / 0.1 s)",
            "steady TV, L/h (0.01 s / 0.1 s)",
            "held-out success (0.01 s / 0.1 s)",
        ]
        atomic_write_json(
            args.json,
            {
                "command": COMMAND,
                "tables": {"sampling": {"columns": columns, "rows": rows}},
                "values": {
                    "same_held_out": "yes" if same_success else "no",
                    "tuned_ise_gap": f"{100 * ise_gap:.1f} %",
                    "order.fine": order["0.01 s"],
                    "order.coarse": order["0.1 s"],
                    "wall.fine": f"{walls['0.01 s']:.0f} s",
                    "wall.coarse": f"{walls['0.1 s']:.0f} s",
                    "wall.ratio": f"{walls['0.01 s'] / walls['0.1 s']:.1f}",
                    **figures,
                },
            },
        )


if __name__ == "__main__":
    main()
