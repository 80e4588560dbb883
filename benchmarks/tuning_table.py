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
    """The runs so far and the tables and values they make, in one atomic write."""
    tables = {"optimisers": table(done), "gains": gains_table(done)}
    data = {"command": COMMAND, "tables": tables, "values": values(done), "runs": done}
    atomic_write_json(path, data)


def _runs(done: dict, name: str, method: str) -> list[dict]:
    return [v for k, v in done.items() if k.split("|")[:2] == [name, method]]


GAINS = ("kp", "ki", "kd", "k", "ksc")  # the gains table's columns


def gains_table(done: dict) -> dict:
    """Each method's mean best gains beside the paper's, per scenario ("–": not tuned)."""
    rows = []
    for name in SCENARIOS:
        if not any(k.startswith(name + "|") for k in done):
            continue
        paper = smcsim.load(name)
        tuned = PARAMS[name]
        rows.append(
            [
                f"`{name}`",
                "paper's gains",
                *(f"{paper[k]:.4g}" if k in tuned else "–" for k in GAINS),
            ]
        )
        for method in METHODS:
            runs = _runs(done, name, method)
            if runs:
                mean = {k: np.mean([r["best_gains"][k] for r in runs]) for k in tuned}
                rows.append(["", method, *(f"{mean[k]:.4g}" if k in tuned else "–" for k in GAINS)])
    return {"columns": ["scenario", "gains", "Kp", "Ki", "Kd", "k", "ksc"], "rows": rows}


def values(done: dict) -> dict:
    """The figures the docs quote: MPSO against PSO and the literal schedule, how much the
    tuned gains cut the tuning ISE, and how their held-out ISE compares with the paper's."""
    out = {}
    for name in SCENARIOS:
        means = {
            m: np.mean([r["best_cost"] for r in _runs(done, name, m)])
            for m in METHODS
            if _runs(done, name, m)
        }
        if not means:
            continue
        paper = next(v for k, v in done.items() if k.startswith(name + "|"))
        if "mpso" in means and "pso" in means:
            out[f"{name}.mpso_vs_pso"] = f"{100 * (means['mpso'] / means['pso'] - 1):+.1f} %"
        if "mpso" in means and "mpso-literal" in means:
            ratio = means["mpso-literal"] / means["mpso"] - 1
            out[f"{name}.literal_vs_mpso"] = f"{100 * ratio:+.1f} %"
        cut = 1 - np.array(list(means.values())) / paper["paper_cost"]
        out[f"{name}.tuning_cut"] = f"{100 * cut.min():.0f} – {100 * cut.max():.0f} %"
        paper_median = np.median(paper["paper_validation_cases"])
        medians = [
            np.mean([np.median(r["validation_cases"]) for r in _runs(done, name, m)]) for m in means
        ]
        lo, hi = min(medians) / paper_median, max(medians) / paper_median
        out[f"{name}.held_out_vs_paper"] = f"{lo:.2g} – {hi:.2g}x"
        for i, cost in enumerate(paper["paper_validation_cases"]):
            out[f"{name}.paper_case_{i}"] = f"{cost:.3g}"
        keys = PARAMS[name]
        for k in keys:
            tuned = [r["best_gains"][k] for m in means for r in _runs(done, name, m)]
            out[f"{name}.{k}"] = f"{min(tuned):.3g} – {max(tuned):.3g}"
        if "kd" in keys:
            ratio = [
                r["best_gains"]["kp"] / r["best_gains"]["kd"]
                for m in means
                for r in _runs(done, name, m)
            ]
            out[f"{name}.kp_over_kd"] = f"{min(ratio):.3g} – {max(ratio):.3g}"
    return out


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
