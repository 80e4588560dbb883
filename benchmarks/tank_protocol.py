"""The tank task's protocol against the scenario's own: the benchmark's verdict on
``tank-leak`` as the benchmark runs it (``smcsim.tuning.benchmark.TANK_PROTOCOL``) and on
the scenario as it stands (1200 s at the paper's 0.01 s), on a subset of the protocol
measured in one run: each law's untuned gains and its first seed's nominal tuning at the
protocol's MPSO 50 x 90, each judged on the nominal tank and on the seed's 200 held-out
tanks.

The benchmark shortens the tank so that its full protocol fits the hour
(``docs/benchmark.md``, "Cost"); this script is the check that the shorter task gives the
verdict the longer one gives: per law and gain set, the nominal ISE, the steady TV (over
the two tasks' steady windows: a law that moves only at the set point step has the same
TV in both, a chattering law's grows with the window), the nominal and the held-out
success, the laws' order by tuned cost, and the wall time of each.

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
# the protocol's tuning and held-out draw, on its first seed and nominal tuning alone
BUDGET = bm.Budget(seeds=1, samples=0, sweep=(), sensitivity=())
LONG = "tank-leak-1200s"


def _run(name: str) -> tuple[dict, float]:
    t0 = time.perf_counter()
    report = bm.run_benchmark(name, budget=BUDGET)
    return report, time.perf_counter() - t0


def _nominal_success(report: dict) -> dict[str, bool]:
    """Each unit's nominal success, by ``LAW.MODE`` (a law's ``/`` written ``-``)."""
    return {
        f"{r['law'].replace('/', '-')}.{r['mode']}": bool(r["nominal"]["success"])
        for r in report["results"]
        if r["scale"] is None
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    bm.TASKS[LONG] = dataclasses.replace(bm.TASKS["tank-leak"], overrides={})
    reports, walls = {}, {}
    for label, name in (("long", LONG), ("task", "tank-leak")):
        reports[label], walls[label] = _run(name)
        print(f"{name}: {walls[label]:.0f} s", flush=True)
    values = {label: r["values"] for label, r in reports.items()}
    success = {label: _nominal_success(r) for label, r in reports.items()}
    rows, figures = [], {}
    for law in reports["task"]["laws"]:
        for mode in ("defaults", "nominal"):
            k = f"{law.replace('/', '-')}.{mode}"
            for label in reports:
                for name in ("ise", "tv", "held_out"):
                    figures[f"{k}.{name}.{label}"] = values[label][f"{k}.{name}"]
                figures[f"{k}.success.{label}"] = "yes" if success[label][k] else "no"
            rows.append(
                [
                    f"`{law}`",
                    mode,
                    *(
                        " / ".join(figures[f"{k}.{name}.{label}"] for label in reports)
                        for name in ("ise", "tv", "success", "held_out")
                    ),
                ]
            )
    order = {label: v["sensitivity.base.order"] for label, v in values.items()}
    # each run's tuned costs (the first seed's nominal tuning), the best law's lead over
    # the next, and how far apart the others lie
    for label, v in values.items():
        costs = sorted(
            (float(v[f"sensitivity.base.cost.{law.replace('/', '-')}"]), law)
            for law in reports[label]["laws"]
        )
        for cost, law in costs:
            figures[f"{law.replace('/', '-')}.cost.{label}"] = f"{cost:.6g}"
        figures[f"lead.{label}"] = f"{100 * (1 - costs[0][0] / costs[1][0]):.1f} %"
        figures[f"rest_spread.{label}"] = f"{100 * (costs[-1][0] / costs[1][0] - 1):.1f} %"
    for label in reports:
        print(f"order by tuned cost, {label}: {order[label]}")
    same = [k for k in success["task"] if success["task"][k] == success["long"][k]]
    print(f"nominal success the same for {len(same)} of {len(success['task'])} gain sets")
    if args.json:
        short = f"{bm.TANK_PROTOCOL['duration']:g} s"
        both = f"(1200 s / {short})"
        columns = [
            "law",
            "gains",
            f"nominal ISE, cm² s {both}",
            f"steady TV, L/h {both}",
            f"nominal success {both}",
            f"held-out success {both}",
        ]
        atomic_write_json(
            args.json,
            {
                "command": COMMAND,
                "tables": {"protocol": {"columns": columns, "rows": rows}},
                "values": {
                    "order.long": order["long"],
                    "order.task": order["task"],
                    "same_order": "yes" if order["long"] == order["task"] else "no",
                    "same_success": f"{len(same)} of {len(success['task'])}",
                    "wall.long": f"{walls['long']:.0f} s",
                    "wall.task": f"{walls['task']:.0f} s",
                    "wall.ratio": f"{walls['long'] / walls['task']:.1f}",
                    **figures,
                },
            },
        )


if __name__ == "__main__":
    main()
