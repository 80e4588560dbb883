"""The optimiser table of the README: every method on the same budget over 5 seeds.

For each scenario and method, ``smcsim.tuning.tune`` at the paper's budget (50 x 90) with
seeds 0-4; the mean and spread of the best cost (ISE on the tuning case) and of the
held-out validation cost, and the wall time, beside the paper's gains. A held-out case
that diverges costs a penalty of order 1e18, so the table gives the median case and
counts the failed ones. Every run is kept in ``--json`` (atomically, after every run,
under ``runs``, beside the rendered ``tables`` that ``benchmarks/render_results.py``
writes into the docs), so an interrupted table resumes where it stopped. Scenarios may be
split across processes with ``--scenarios``, and methods re-run alone with ``--methods``
(the others' rows are kept from the JSON).

Usage: ``python benchmarks/tuning_table.py --json docs/results/tuning_table.json``
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

import smcsim
from smcsim.io import atomic_write_json
from smcsim.tuning import METHODS, tune
from smcsim.tuning.problem import PENALTY  # a failed held-out run costs at least this

SCENARIOS = ("vdp-track", "cartpole-balance", "tank-leak")
PARAMS = {
    "vdp-track": ["kp", "ki", "kd", "k", "ksc"],
    "cartpole-balance": ["kp", "ki", "kd", "k", "ksc"],
    "tank-leak": ["kp", "ki", "k", "ksc"],  # Kd is unused on a first-order plant
}


COMMAND = "python benchmarks/tuning_table.py --json docs/results/tuning_table.json"


def save(path: str, done: dict) -> None:
    """The runs so far and the table they make, in one atomic write."""
    atomic_write_json(
        path, {"command": COMMAND, "tables": {"optimisers": table(done)}, "runs": done}
    )


def run_all(path: str, scenarios, seeds, iters: int, methods=METHODS) -> dict:
    done = {}
    if os.path.exists(path):
        with open(path) as fh:
            done = json.load(fh).get("runs", {})
    for name in scenarios:
        # the paper's law: no anti-windup (it acts on the tank, whose pump saturates)
        config = smcsim.load(name, {"anti_windup": "off"})
        for method in methods:
            for seed in seeds:
                key = f"{name}|{method}|{seed}"
                if key in done:
                    continue
                report, _, _ = tune(
                    config, "pid-smc", params=PARAMS[name], method=method, seed=seed, iters=iters
                )
                done[key] = {
                    "best_cost": report["best_cost"],
                    "validation": report["validation"]["best_mean"],
                    "validation_cases": report["validation"]["best"],
                    "paper_validation_cases": report["validation"]["paper"],
                    "paper_cost": report["paper_cost"],
                    "paper_validation": report["validation"]["paper_mean"],
                    "wall_time_s": report["wall_time_s"],
                    "best_gains": report["best_gains"],
                }
                save(path, done)
                held_out = report["validation"]["best_mean"]
                print(
                    f"{key}: best {report['best_cost']:.4g}, held-out mean of the completed "
                    f"cases {held_out if held_out is None else f'{held_out:.4g}'}, "
                    f"{report['wall_time_s']:.1f} s",
                    flush=True,
                )
    return done


COLUMNS = [
    "scenario",
    "optimiser",
    "best ISE, mean ± sd",
    "held-out ISE, median case, mean ± sd",
    "held-out runs that failed",
    "wall (s)",
]


def table(done: dict) -> dict:
    """The optimiser table of the runs in ``done``, as the results renderer reads it."""
    rows = []
    for name in SCENARIOS:
        of_scenario = {k: v for k, v in done.items() if k.startswith(name + "|")}
        if not of_scenario:
            continue
        first = next(iter(of_scenario.values()))
        paper = np.array(first["paper_validation_cases"])
        failed = int(np.sum(paper >= PENALTY))
        rows.append(
            [
                f"`{name}`",
                "paper's gains",
                f"{first['paper_cost']:.4g}",
                f"{np.median(paper):.4g}",
                f"{failed} of {paper.size}",
                "–",
            ]
        )
        for method in METHODS:
            runs = [v for k, v in of_scenario.items() if k.split("|")[1] == method]
            if not runs:
                continue
            best = np.array([r["best_cost"] for r in runs])
            cases = np.array([r["validation_cases"] for r in runs])  # (seeds, cases)
            median = np.median(cases, axis=1)
            failed = int(np.sum(cases >= PENALTY))
            wall = np.mean([r["wall_time_s"] for r in runs])
            rows.append(
                [
                    "",
                    f"{method} ({len(runs)} seeds)",
                    f"{best.mean():.4g} ± {best.std():.2g}",
                    f"{median.mean():.4g} ± {median.std():.2g}",
                    f"{failed} of {cases.size}",
                    f"{wall:.1f}",
                ]
            )
    return {"columns": COLUMNS, "rows": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--json", default="docs/results/tuning_table.json", help="results file (resumable)"
    )
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--iters", type=int, default=90)
    parser.add_argument("--methods", default=",".join(METHODS), help="methods to run")
    args = parser.parse_args()
    scenarios = [s for s in args.scenarios.split(",") if s]
    methods = [m for m in args.methods.split(",") if m]
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        parser.error(f"unknown methods {', '.join(unknown)}; methods: {', '.join(METHODS)}")
    done = run_all(args.json, scenarios, range(args.seeds), args.iters, methods)
    save(args.json, done)
    result = table(done)
    print(" | ".join(result["columns"]))
    for row in result["rows"]:
        print(" | ".join(row))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
