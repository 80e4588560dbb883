"""The tank task's protocol against the scenario's own: the benchmark's verdict on
``tank-leak`` as the benchmark runs it (``smcsim.tuning.benchmark.TANK_PROTOCOL``: the
events 5 times closer, 240 s at 0.025 s) and on the scenario as it stands (1200 s at the
paper's 0.01 s, 12.5 times the control periods a run), on the same reduced budget,
measured in one run.

The benchmark shortens the tank so that its full protocol fits the hour
(``docs/benchmark.md``, "Cost"); this script is the check that the shorter task gives the
verdict the longer one gives: per law and gain set, the nominal ISE, the steady TV (over
windows of 1100 s and 200 s: a law that moves only at the set point step has the same
TV in both, a chattering law's grows with the window) and the held-out success of each,
the laws' order by tuned cost, and the wall time of each benchmark.

``--json PATH`` writes the figures for ``benchmarks/render_results.py``
(``docs/results/tank_protocol.json``). Run it with nothing else on the machine.

Usage: ``python benchmarks/tank_protocol.py [--json PATH]``
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from smcsim.io import atomic_write_json
from smcsim.tuning import benchmark as bm

COMMAND = "python benchmarks/tank_protocol.py --json docs/results/tank_protocol.json"
# the docs' reduced budget (docs/benchmark.md)
BUDGET = bm.Budget(particles=10, iters=10, seeds=2, samples=2, holdout=50, sweep=(0.0, 10.0))
LONG = "tank-leak-1200s"


def _run(name: str) -> tuple[dict, float]:
    t0 = time.perf_counter()
    report = bm.run_benchmark(name, budget=BUDGET)
    return report, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    bm.TASKS[LONG] = dataclasses.replace(bm.TASKS["tank-leak"], overrides={})
    reports, walls = {}, {}
    for label, name in (("long", LONG), ("task", "tank-leak")):
        reports[label], walls[label] = _run(name)
        print(f"{name}: {walls[label]:.0f} s", flush=True)
    long, task = reports["long"]["values"], reports["task"]["values"]
    laws = reports["task"]["laws"]
    rows, figures = [], {}
    same_success = True  # the tuned gain sets' held-out success, both ways
    ise_gap = 0.0
    for law in laws:
        key = law.replace("/", "-")
        for mode in ("defaults", "nominal", "robust"):
            k = f"{key}.{mode}"
            a, b = float(long[f"{k}.ise"]), float(task[f"{k}.ise"])
            if mode != "defaults":
                same_success &= long[f"{k}.held_out"] == task[f"{k}.held_out"]
                ise_gap = max(ise_gap, abs(b - a) / a)
            for name in ("ise", "tv", "held_out"):
                figures[f"{k}.{name}.long"] = long[f"{k}.{name}"]
                figures[f"{k}.{name}.task"] = task[f"{k}.{name}"]
            rows.append(
                [
                    f"`{law}`",
                    mode,
                    f"{long[f'{k}.ise']} / {task[f'{k}.ise']}",
                    f"{long[f'{k}.tv']} / {task[f'{k}.tv']}",
                    f"{long[f'{k}.held_out']} / {task[f'{k}.held_out']}",
                ]
            )
    order = {label: r["values"]["sensitivity.base.order"] for label, r in reports.items()}
    for label in reports:
        print(f"order by tuned cost, {label}: {order[label]}")
    print(f"tuned held-out success the same: {same_success}; tuned ISE within {ise_gap:.1%}")
    if args.json:
        columns = [
            "law",
            "gains",
            "nominal ISE, cm² s (1200 s / 240 s)",
            "steady TV, L/h (1200 s / 240 s)",
            "held-out success (1200 s / 240 s)",
        ]
        atomic_write_json(
            args.json,
            {
                "command": COMMAND,
                "tables": {"protocol": {"columns": columns, "rows": rows}},
                "values": {
                    "same_held_out_tuned": "yes" if same_success else "no",
                    "tuned_ise_gap": f"{100 * ise_gap:.1f} %",
                    "order.long": order["long"],
                    "order.task": order["task"],
                    "wall.long": f"{walls['long']:.0f} s",
                    "wall.task": f"{walls['task']:.0f} s",
                    "wall.ratio": f"{walls['long'] / walls['task']:.1f}",
                    **figures,
                },
            },
        )


if __name__ == "__main__":
    main()
