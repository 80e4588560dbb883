"""The optimiser table of the README: every method on the same budget over 5 seeds.

For each scenario and method, ``smcsim.tuning.tune`` at the paper's budget (50 x 90) with
seeds 0-4; the mean and spread of the best cost (ISE on the tuning case) and of the
held-out validation cost, and the wall time, beside the paper's gains. A held-out case
that diverges costs a penalty of order 1e18, so the table gives the median case and
counts the failed ones. Results are kept
in ``--json`` (atomically, after every run), so an interrupted table resumes where it
stopped. Scenarios may be split across processes with ``--scenarios``, and methods re-run
alone with ``--methods`` (the others' rows are kept from the JSON).

Usage: ``python benchmarks/tuning_table.py --json tuning_table.json``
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


def run_all(path: str, scenarios, seeds, iters: int, methods=METHODS) -> dict:
    done = {}
    if os.path.exists(path):
        with open(path) as fh:
            done = json.load(fh)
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
                atomic_write_json(path, done)
                held_out = report["validation"]["best_mean"]
                print(
                    f"{key}: best {report['best_cost']:.4g}, held-out mean of the completed "
                    f"cases {held_out if held_out is None else f'{held_out:.4g}'}, "
                    f"{report['wall_time_s']:.1f} s",
                    flush=True,
                )
    return done


def table(done: dict) -> str:
    lines = [
        "| scenario | optimiser | best ISE, mean ± sd | held-out ISE, median case, mean ± sd "
        "| held-out runs that failed | wall (s) |",
        "|---|---|---|---|---|---|",
    ]
    for name in SCENARIOS:
        rows = {k: v for k, v in done.items() if k.startswith(name + "|")}
        if not rows:
            continue
        first = next(iter(rows.values()))
        paper = np.array(first["paper_validation_cases"])
        lines.append(
            f"| `{name}` | paper's gains | {first['paper_cost']:.4g} | "
            f"{np.median(paper):.4g} | {int(np.sum(paper >= PENALTY))} of {paper.size} | – |"
        )
        for method in METHODS:
            runs = [v for k, v in rows.items() if k.split("|")[1] == method]
            if not runs:
                continue
            best = np.array([r["best_cost"] for r in runs])
            cases = np.array([r["validation_cases"] for r in runs])  # (seeds, cases)
            median = np.median(cases, axis=1)
            failed = int(np.sum(cases >= PENALTY))
            wall = np.mean([r["wall_time_s"] for r in runs])
            lines.append(
                f"| | {method} ({len(runs)} seeds) | {best.mean():.4g} ± {best.std():.2g} | "
                f"{median.mean():.4g} ± {median.std():.2g} | {failed} of {cases.size} | "
                f"{wall:.1f} |"
            )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default="tuning_table.json", help="results file (resumable)")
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
    print(table(done))


if __name__ == "__main__":
    main()
