"""The cart-pole's analytic twin (``plant=twin``) against MuJoCo: the same verdicts on a
mismatch draw, and the speed of each, measured in one run as ratios.

1. ``agreement``: ``cartpole-swingup`` with the shipped swing-up over the wide envelope
   (:data:`smcsim.study.envelopes.WIDE_CARTPOLE_ENVELOPE`, twice the sensor noise; slider
   friction, delay and noise included), the 200-plant held-out draw of
   ``docs/robustness.md`` (seed 1000003), once on MuJoCo and once on the twin: the plants
   whose success agrees, and each plant's largest angle gap. Target (ours, from the
   twin's issue): the same success or failure on at least 98 % of the plants.
2. ``speed``: episodes per second of the closed loop (``simulate`` of a built scenario)
   on each plant, one run and 400 runs in one call: the rig with the swing-up controller
   and the paper's balance with PID-SMC (on MuJoCo the engine's period loop, the law
   compiled; on the twin the whole loop one compiled call). Each timed twice,
   alternating, the faster kept, after a warm-up call that compiles. Target (ours, from
   the twin's issue): the twin's rig with the swing-up at least 30 times MuJoCo's, one
   run and 400.
3. ``workloads``: ``smcsim tune cartpole-balance`` at the paper's budget on MuJoCo and on
   the twin (target, ours: 3x), and 200 swing-ups of the standard envelope in one engine
   call, the swing-up compiled on MuJoCo and on the twin, against the Python swing-up on
   MuJoCo (``compiled=False``; target, ours: 5x).

``--json PATH`` writes the tables for ``benchmarks/render_results.py``
(``docs/results/twin_gap.json``). Run it with nothing else on the machine.

Usage: ``python benchmarks/twin_gap.py [--plants 200] [--json PATH]`` (about 6 minutes on
2 cores).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim.io import atomic_write_json
from smcsim.sim.engine import simulate
from smcsim.study import Study, run_study
from smcsim.study.envelopes import WIDE_CARTPOLE_ENVELOPE, WIDE_CARTPOLE_SENSOR_NOISE

COMMAND = "python benchmarks/twin_gap.py --json docs/results/twin_gap.json"
HOLDOUT_SEED = 1_000_003


def _study(plant: str, plants: int):
    study = Study(
        "cartpole-swingup",
        {**WIDE_CARTPOLE_SENSOR_NOISE, "plant": plant},
        ("swingup",),
        WIDE_CARTPOLE_ENVELOPE,
        plants,
        HOLDOUT_SEED,
    )
    t0 = time.perf_counter()
    rows = run_study(study).rows
    return rows, time.perf_counter() - t0


def agreement(plants: int, values: dict[str, str]) -> dict[str, Any]:
    engine, engine_s = _study("mujoco", plants)
    twin, twin_s = _study("twin", plants)
    ok_e = np.array([bool(r["success"]) for r in engine])
    ok_t = np.array([bool(r["success"]) for r in twin])
    same = ok_e == ok_t
    times = [np.array([r["swingup_time_s"] for r in rows], dtype=float) for rows in (engine, twin)]
    both = ok_e & ok_t
    gap = np.abs(times[0][both] - times[1][both])
    met = same.mean() >= 0.98
    values["twin_agreement"] = f"{100 * same.mean():.1f} %"
    values["twin_disagree"] = f"{(~same).sum()} of {plants}"
    values["twin_engine_success"] = f"{100 * ok_e.mean():.1f} %"
    values["twin_success"] = f"{100 * ok_t.mean():.1f} %"
    values["twin_time_gap_median"] = f"{np.median(gap):.3g} s" if gap.size else "-"
    return {
        "agreement": {
            "columns": [
                f"shipped swing-up, wide envelope, {plants} held-out plants",
                "MuJoCo",
                "twin",
                "target (ours)",
            ],
            "rows": [
                [
                    "success",
                    f"{ok_e.sum()} ({100 * ok_e.mean():.1f} %)",
                    f"{ok_t.sum()} ({100 * ok_t.mean():.1f} %)",
                    "",
                ],
                [
                    "the same success or failure",
                    f"{same.sum()} of {plants} ({100 * same.mean():.1f} %)",
                    "",
                    f">= 98 %: {'met' if met else 'missed'}",
                ],
                [
                    "swing-up time where both succeed, median absolute difference",
                    f"{np.median(gap):.3g} s (max {gap.max():.3g} s)" if gap.size else "-",
                    "",
                    "",
                ],
                ["study wall time", f"{engine_s:.1f} s", f"{twin_s:.1f} s", ""],
            ],
        }
    }


def _rate(name: str, overrides: dict, controller: str, n: int) -> float:
    """Episodes per second of the closed loop (``simulate``; the scenario built before)."""
    setup = sc.build(sc.load(name, overrides), controller, n=n)
    t0 = time.perf_counter()
    simulate(setup.spec, setup.controller)
    return n / (time.perf_counter() - t0)


def speed(values: dict[str, str]) -> dict[str, Any]:
    cases = [
        ("cartpole-balance-rig", "swingup", "the rig, swing-up controller"),
        ("cartpole-balance", "pid-smc", "the paper's balance, PID-SMC"),
    ]
    rows = []
    for name, controller, label in cases:
        for n in (1, 400):
            for plant in ("mujoco", "twin"):  # warm-up: compile, load
                _rate(name, {"plant": plant}, controller, 1)
            best = {"mujoco": 0.0, "twin": 0.0}
            for _ in range(2):
                for plant in best:
                    best[plant] = max(best[plant], _rate(name, {"plant": plant}, controller, n))
            ratio = best["twin"] / best["mujoco"]
            key = f"{name}.{n}"
            values[f"speed.{key}.ratio"] = f"{ratio:.1f}"
            target = ""
            if controller == "swingup":
                target = f">= 30x: {'met' if ratio >= 30 else 'missed'}"
            rows.append(
                [
                    f"{label}, {n} run{'s' if n > 1 else ''}",
                    f"{best['mujoco']:.3g}",
                    f"{best['twin']:.3g}",
                    f"{ratio:.1f}",
                    target,
                ]
            )
    return {
        "speed": {
            "columns": [
                "closed loop (10 s episodes)",
                "MuJoCo (episodes/s)",
                "twin (episodes/s)",
                "twin / MuJoCo",
                "target (ours)",
            ],
            "rows": rows,
        }
    }


def workloads(values: dict[str, str]) -> dict[str, Any]:
    """The commands the twin is for, on each plant in the same run: a tuning run of the
    paper's balance at the paper's budget (MPSO 50 x 90, the command's defaults), and 200
    swing-ups over the standard envelope in one engine call (the swing-up compiled, and, as
    the baseline, the Python swing-up on MuJoCo)."""
    from smcsim.study.envelopes import CARTPOLE_ENVELOPE
    from smcsim.study.vary import design, parse_variation
    from smcsim.tuning import tune
    from smcsim.tuning.problem import default_params

    rows = []
    wall = {}
    for plant in ("mujoco", "twin"):
        config = sc.load("cartpole-balance", {"plant": plant})
        t0 = time.perf_counter()
        tune(config, "pid-smc", params=default_params("pid-smc", config), seed=0)
        wall[plant] = time.perf_counter() - t0
    ratio = wall["mujoco"] / wall["twin"]
    values["tune.ratio"] = f"{ratio:.1f}"
    rows.append(
        [
            "smcsim tune cartpole-balance (MPSO 50 x 90): on MuJoCo, then --plant twin",
            f"{wall['mujoco']:.1f} s",
            f"{wall['twin']:.1f} s",
            f"{ratio:.1f}",
            f">= 3x: {'met' if ratio >= 3 else 'missed'}",
        ]
    )
    base = sc.load("cartpole-swingup")
    draw = design(tuple(parse_variation(v, base) for v in CARTPOLE_ENVELOPE), 200, 0)
    batch = {name: np.asarray(col) for name, col in draw.values.items()}
    times = {}
    for label, plant, compiled in (
        ("python", "mujoco", False),
        ("mujoco", "mujoco", None),
        ("twin", "twin", None),
    ):
        setup = sc.build(
            sc.load("cartpole-swingup", {"plant": plant}), "swingup", n=200, batch=batch
        )
        t0 = time.perf_counter()
        simulate(setup.spec, setup.controller, compiled=compiled)
        times[label] = time.perf_counter() - t0
    for label in ("mujoco", "twin"):
        ratio = times["python"] / times[label]
        values[f"swingups.{label}.ratio"] = f"{ratio:.1f}"
        rows.append(
            [
                f"200 swing-ups, standard envelope, {'MuJoCo' if label == 'mujoco' else 'twin'}"
                ", the swing-up compiled",
                f"{times['python']:.2f} s (the Python swing-up on MuJoCo)",
                f"{times[label]:.2f} s",
                f"{ratio:.1f}",
                f">= 5x: {'met' if ratio >= 5 else 'missed'}",
            ]
        )
    return {
        "workloads": {
            "columns": ["workload", "baseline", "this way", "speed-up", "target (ours)"],
            "rows": rows,
        }
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plants", type=int, default=200)
    p.add_argument("--json", metavar="PATH")
    args = p.parse_args()
    values: dict[str, str] = {}
    tables: dict[str, Any] = {}
    t0 = time.perf_counter()
    tables.update(agreement(args.plants, values))
    print(f"agreement: {time.perf_counter() - t0:.0f} s", flush=True)
    t0 = time.perf_counter()
    tables.update(speed(values))
    print(f"speed: {time.perf_counter() - t0:.0f} s", flush=True)
    t0 = time.perf_counter()
    tables.update(workloads(values))
    print(f"workloads: {time.perf_counter() - t0:.0f} s", flush=True)
    for name, table in tables.items():
        print(f"\n{name}")
        for row in [table["columns"], *table["rows"]]:
            print("  " + " | ".join(str(c) for c in row))
    if args.json:
        atomic_write_json(args.json, {"command": COMMAND, "tables": tables, "values": values})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
