"""Robust tuning against nominal tuning, judged on held-out plants, with its speed.

- ``balance``: ``cartpole-balance``, pid-smc, MPSO at the paper's budget (50 x 90), seed
  0: tuned on the nominal plant (``smcsim tune cartpole-balance``), and tuned over M = 16
  plants of :data:`smcsim.study.envelopes.BALANCE_ENVELOPE` (risk ``mean``, capped).
  Each gain set (the paper's, the nominally tuned, the robust-tuned) on the same
  held-out draw of 200 plants (seed 1000003) and on the nominal plant (its ISE: the
  price of robustness). Targets: robust-tuned success >= 98 % with a Wilson lower bound
  >= 0.95; the robust run in at most 5 minutes.
- ``backends``: the same robust run with ``--iters`` cut to ``--backend-iters`` (default
  10; the whole budget on each backend would triple the benchmark's time), in this
  process, on 2 local processes and on a 2-worker Dask LocalCluster (the last two
  ``--backend-repeats`` times, interleaved, the fastest kept): wall times, their ratio
  (target: the cluster within 1.25x of the processes) and whether the results are
  identical.
- ``swingup``: ``cartpole-swingup`` over :data:`WIDE_CARTPOLE_ENVELOPE` with twice the
  sensor noise: the shipped defaults on a 200-plant held-out draw, then swing-up and
  balance gains tuned over ``--swing-plants`` plants (cost ``swingup``, risk ``mean``) at
  a reduced budget (``--swing-particles`` x ``--swing-iters``; stated in the table) on the
  same draw, with the nominal swing-up time. Targets: >= 95 % held out, nominal time <= 2.2 s.
  Beside them, the reachability reference (:func:`smcsim.study.pump_limit.reachability`)
  on each held-out plant: the plants that the greedy full-force pump, the pump with
  recentring or an optimised force sequence bring to upright energy before the success
  window opens, with the cart on its track; a lower bound on the reachable plants, which
  the target is read against.
- ``wilson``: the 95 % Wilson interval of a held-out success rate for several held-out
  sizes (closed form), to choose ``--holdout``, and the chance that M tuning plants
  include one from a region of the envelope of a given share (``1 - (1 - p)^M``), to
  choose ``--samples``.

``--json PATH`` writes the tables for ``benchmarks/render_results.py``
(``docs/results/robust_tuning.json``). Run it with nothing else on the machine.

Usage: ``python benchmarks/robust_tuning.py [--backend-iters 10] [--backend-repeats 2]
[--only SECTION] [--json PATH]`` (about 20 minutes on 2 cores; ``--only`` re-measures one
section and keeps the others in the JSON).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import numpy as np

import smcsim
from smcsim.io import atomic_write_json
from smcsim.plants.cartpole import CartPoleParams
from smcsim.sim.metrics import swingup_metrics
from smcsim.study import Study, run_study, summarize, wilson
from smcsim.study.envelopes import (
    BALANCE_ENVELOPE,
    WIDE_CARTPOLE_ENVELOPE,
    WIDE_CARTPOLE_SENSOR_NOISE,
)
from smcsim.study.pump_limit import reachability
from smcsim.tuning import tune
from smcsim.tuning.parallel import Backend
from smcsim.tuning.robust import Envelope

COMMAND = "python benchmarks/robust_tuning.py --json docs/results/robust_tuning.json"
BALANCE_PARAMS = ["kp", "ki", "kd", "k", "ksc"]
SWING_PARAMS = ["swing_energy_gain", "swing_cart_kx", "swing_cart_kv", "kp", "kd", "k", "ksc"]


def _pct(entry: dict[str, Any]) -> str:
    lo, hi = entry["success_rate_95ci"]
    return f"{100 * entry['success_rate']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _verdict(held: bool) -> str:
    return "within" if held else "outside"


def _gains(g: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.4g}" for k, v in g.items())


def balance(values: dict[str, str]) -> dict[str, Any]:
    config = smcsim.load("cartpole-balance")
    t0 = time.perf_counter()
    nominal, _, _ = tune(config, "pid-smc", params=BALANCE_PARAMS, seed=0)
    nominal_wall = time.perf_counter() - t0
    env = Envelope(BALANCE_ENVELOPE, samples=16, holdout=200)
    t0 = time.perf_counter()
    robust, _, _ = tune(
        config,
        "pid-smc",
        params=BALANCE_PARAMS,
        seed=0,
        envelope=env,
        compare={"nominally tuned": nominal["best_gains"]},
    )
    wall = time.perf_counter() - t0
    held = robust["holdout"]["gains"]
    nominal_cost = {
        "paper": robust["nominal_cost"]["paper"],
        "nominally tuned": nominal["best_cost"],
        "tuned": robust["nominal_cost"]["tuned"],
    }
    rows = []
    for label, name in (
        ("paper", "the paper's gains"),
        ("nominally tuned", "tuned on the nominal plant"),
        ("tuned", "robust-tuned (M = 16, risk mean)"),
    ):
        entry = held[label]
        stats = entry["metrics"]["final_max_abs_error"]
        risk = entry["risk_cost"]
        rows.append(
            [
                name,
                _gains(entry["gains"]),
                _pct(entry),
                "failed runs" if risk is None else f"{risk:.4g}",
                f"{stats['median']:.4g} / {stats['p95']:.4g}" if stats["n"] else "-",
                f"{nominal_cost[label]:.4g}",
            ]
        )
    tuned = held["tuned"]
    lower = tuned["success_rate_95ci"][0]
    met = tuned["success_rate"] >= 0.98 and lower >= 0.95
    values["balance_success"] = f"{100 * tuned['success_rate']:.1f} %"
    values["balance_lower"] = f"{lower:.3f}"
    values["balance_paper_success"] = f"{100 * held['paper']['success_rate']:.1f} %"
    values["balance_nominal_success"] = f"{100 * held['nominally tuned']['success_rate']:.1f} %"
    values["balance_wall_s"] = f"{wall:.0f} s"
    targets = [
        [
            "robust-tuned success on 200 held-out plants",
            f"{_pct(tuned)}, Wilson lower bound {lower:.3f}",
            f">= 98 %, lower bound >= 0.95: {_verdict(met)}",
        ],
        [
            "robust tuning run (50 x 90, 16 plants, capped, this process)",
            f"{wall:.0f} s ({100 * robust['capping']['periods_simulated_fraction']:.0f} % of "
            f"control periods simulated; nominal tuning {nominal_wall:.0f} s)",
            f"<= 300 s: {_verdict(wall <= 300)}",
        ],
    ]
    return {
        "balance": {
            "columns": [
                "gains",
                "values",
                "held-out success [95 % CI]",
                "held-out mean ISE",
                "final max abs error median / p95 (rad)",
                "nominal-plant ISE",
            ],
            "rows": rows,
        },
        "balance_targets": {"columns": ["", "measured", "bound (ours)"], "rows": targets},
    }


def backends(iters: int, repeats: int, values: dict[str, str]) -> dict[str, Any]:
    config = smcsim.load("cartpole-balance")
    env = Envelope(BALANCE_ENVELOPE, samples=16, holdout=200)
    walls: dict[str, float] = {}
    reports: dict[str, Any] = {}
    plan = [("this process", Backend())]
    for _ in range(repeats):  # interleaved, the fastest of each kept: the machine drifts
        plan += [
            ("2 local processes", Backend(workers=2)),
            ("Dask LocalCluster, 2 workers", Backend(dask_local=2)),
        ]
    for label, backend in plan:
        t0 = time.perf_counter()
        report, _, _ = tune(
            config,
            "pid-smc",
            params=BALANCE_PARAMS,
            iters=iters,
            seed=0,
            envelope=env,
            validation=[],
            backend=backend,
        )
        wall = time.perf_counter() - t0
        walls[label] = min(wall, walls.get(label, wall))
        if label in reports:
            assert all(report[k] == reports[label][k] for k in ("best_gains", "history"))
        reports[label] = report
    keys = ("best_gains", "best_cost", "history", "holdout", "nominal_cost", "evaluations")
    base = reports["this process"]
    rows = [
        [
            label,
            f"{walls[label]:.1f} s",
            f"{walls[label] / walls['2 local processes']:.2f}",
            "yes" if all(reports[label][k] == base[k] for k in keys) else "no",
        ]
        for label in walls
    ]
    ratio = walls["Dask LocalCluster, 2 workers"] / walls["2 local processes"]
    values["cluster_ratio"] = f"{ratio:.2f}"
    return {
        "backends": {
            "columns": [
                f"backend (robust balance run, 50 x {iters}, 16 plants; fastest of {repeats})",
                "wall time",
                "/ 2 local processes",
                "results identical to this process",
            ],
            "rows": rows,
        }
    }


def _swing_study(overrides: dict[str, Any], samples: int, seed: int) -> tuple[dict, list]:
    study = Study(
        "cartpole-swingup",
        {**WIDE_CARTPOLE_SENSOR_NOISE, **overrides},
        ("swingup",),
        WIDE_CARTPOLE_ENVELOPE,
        samples,
        seed,
    )
    outcome = run_study(study)
    summary = summarize(outcome.rows, outcome.design, ("swingup",), "swingup_time_s")
    return summary["swingup"], outcome.rows


def _halves(rows: list[dict[str, Any]]) -> list[list[str]]:
    """Success in the lower and the upper half of each varied parameter's draws."""
    out = []
    names = [v.partition("=")[0] for v in WIDE_CARTPOLE_ENVELOPE]
    for name in names:
        values = np.array([r[name] for r in rows], dtype=float)
        ok = np.array([bool(r["success"]) for r in rows])
        low = values <= np.median(values)
        out.append([f"`{name}`", f"{100 * ok[low].mean():.0f} %", f"{100 * ok[~low].mean():.0f} %"])
    return out


def _reach_reference(
    rows: list[dict[str, Any]], values: dict[str, str]
) -> tuple[dict[str, Any], np.ndarray]:
    """The reachability reference on each held-out plant: its table, and the plants one of
    its strategies brings to upright energy before the success window opens, on the
    track."""
    config = smcsim.load("cartpole-swingup")
    v = config.values

    def col(name: str) -> np.ndarray:
        return np.array([r[name] for r in rows], dtype=float)

    params = CartPoleParams(
        cart_mass=col("true_cart_mass"),
        pole_mass=col("true_pole_mass"),
        pole_inertia=col("true_pole_inertia"),
        pole_com=col("true_pole_com"),
        hinge_damping=col("true_hinge_damping"),
    )
    reach = reachability(
        params,
        force_limit=v["force_limit"] * col("true_motor_gain"),
        track_limit=v["track_limit"],
        slider_friction=col("true_slider_friction"),
        horizon=v["duration"] - 2.0,  # the swing-up's success window is the last 2 s
        control_period=v["control_period"],
        physics_step=v["physics_step"],
        on_plant=lambda done, total: print(f"  optimised {done} of {total}", flush=True),
    )
    ok = np.array([bool(r["success"]) for r in rows])
    reached, n = reach.reached, len(rows)
    lo, hi = wilson(int(reached.sum()), n)
    names = {
        "greedy": "the greedy full-force pump",
        "recentring": "the pump with recentring (where the greedy one does not)",
        "optimised": "an optimised force sequence, confirmed on MuJoCo (where neither pump does)",
    }
    table_rows = []
    for key, label in names.items():
        mine = reach.strategy == key
        values[f"swing_reach_{key}"] = f"{mine.sum()}"
        table_rows.append([label, f"{mine.sum()}", f"{ok[mine].sum()} of {mine.sum()}"])
    table_rows.append(
        [
            "reached by one of them: at least this many are reachable",
            f"{reached.sum()} ({100 * reached.mean():.1f} % [{100 * lo:.1f}, {100 * hi:.1f}])",
            f"{ok[reached].sum()} of {reached.sum()}",
        ]
    )
    table_rows.append(
        ["by none of them", f"{(~reached).sum()}", f"{ok[~reached].sum()} of {(~reached).sum()}"]
    )
    values["swing_reach_pct"] = f"{100 * reached.mean():.1f} %"
    values["swing_reach_count"] = f"{reached.sum()} of {n}"
    values["swing_reach_none"] = f"{(~reached).sum()} of {n}"
    values["swing_reach_lost"] = f"{reached.sum() - ok[reached].sum()}"
    if not reached.all():
        damping = col("true_hinge_damping")
        values["swing_reach_none_damping"] = f"{damping[~reached].min():.3g}"
    table = {
        "columns": [
            f"held-out plants ({n}), upright energy before the last 2 s on the track, by",
            "plants",
            "the shipped defaults succeed on",
        ],
        "rows": table_rows,
    }
    return table, reached


def _nominal_swingup_time(overrides: dict[str, Any]) -> float | None:
    config = smcsim.load("cartpole-swingup", overrides)
    result = smcsim.run(config)
    m = swingup_metrics(
        result, 0, force_limit=config["force_limit"], track_limit=config["track_limit"]
    )
    return m["swingup_time_s"] if m["success"] else None


def swingup(particles: int, iters: int, plants: int, values: dict[str, str]) -> dict[str, Any]:
    seed, holdout_seed = 0, 1_000_003
    default, rows = _swing_study({}, 200, holdout_seed)
    failed = [r for r in rows if not r["success"]]
    hanging = sum((r["final_max_abs_theta_rad"] or 0.0) > np.pi / 2 for r in failed)
    values["swing_failed_hanging"] = f"{hanging} of {len(failed)}"
    ceiling, reached = _reach_reference(rows, values)
    config = smcsim.load("cartpole-swingup", dict(WIDE_CARTPOLE_SENSOR_NOISE))
    env = Envelope(WIDE_CARTPOLE_ENVELOPE, samples=plants, holdout=200, holdout_seed=holdout_seed)
    t0 = time.perf_counter()
    report, _, _ = tune(
        config,
        "swingup",
        params=SWING_PARAMS,
        particles=particles,
        iters=iters,
        seed=seed,
        cost="swingup",
        envelope=env,
        validation=[],
    )
    wall = time.perf_counter() - t0
    tuned = report["holdout"]["gains"]["tuned"]
    times = {
        "default": _nominal_swingup_time({}),
        "tuned": _nominal_swingup_time(report["best_gains"]),
    }

    def row(name: str, entry: dict[str, Any], nominal: float | None) -> list[str]:
        t = entry["metrics"].get("swingup_time_s", {})
        return [
            name,
            _pct(entry),
            f"{t['median']:.2f} / {t['p95']:.2f}" if t.get("n") else "-",
            "failed" if nominal is None else f"{nominal:.2f} s",
        ]

    met = tuned["success_rate"] >= 0.95 and times["tuned"] is not None and times["tuned"] <= 2.2
    values["swing_default_success"] = f"{100 * default['success_rate']:.1f} %"
    values["swing_tuned_success"] = f"{100 * tuned['success_rate']:.1f} %"
    return {
        "swingup": {
            "columns": [
                "swing-up gains",
                "held-out success [95 % CI]",
                "swing-up time median / p95 (s)",
                "nominal swing-up time",
            ],
            "rows": [
                row("the shipped defaults", default, times["default"]),
                row(
                    f"robust-tuned ({particles} x {iters}, {plants} plants, risk mean, "
                    f"{wall:.0f} s): {_gains(report['best_gains'])}",
                    tuned,
                    times["tuned"],
                ),
            ],
        },
        "swingup_failures": {
            "columns": [
                "the shipped defaults: success where the parameter is",
                "in its draws' lower half",
                "in its upper half",
            ],
            "rows": _halves(rows),
        },
        "swingup_ceiling": ceiling,
        "swingup_targets": {
            "columns": ["", "measured", "bound (ours)"],
            "rows": [
                [
                    "robust-tuned swing-up over the wide envelope",
                    f"{_pct(tuned)}; nominal time "
                    + ("failed" if times["tuned"] is None else f"{times['tuned']:.2f} s")
                    + f"; at least {100 * reached.mean():.1f} % of the draw is reachable",
                    f">= 95 % held out, nominal <= 2.2 s: {_verdict(met)}",
                ]
            ],
        },
    }


def wilson_table() -> dict[str, Any]:
    rows = []
    for n in (50, 100, 200, 500, 1000):
        cells = [str(n)]
        for rate in (1.0, 0.98, 0.95):
            lo, hi = wilson(round(rate * n), n)
            cells.append(f"[{100 * lo:.1f}, {100 * hi:.1f}]")
        rows.append(cells)
    coverage = []
    for p in (0.01, 0.02, 0.05, 0.1):
        coverage.append(
            [f"{100 * p:g} %"] + [f"{100 * (1 - (1 - p) ** m):.0f} %" for m in (8, 16, 32, 64)]
        )
    return {
        "coverage": {
            "columns": [
                "share of the envelope where the gains fail",
                "chance that 8 tuning plants hit it",
                "16 plants",
                "32 plants",
                "64 plants",
            ],
            "rows": coverage,
        },
        "wilson": {
            "columns": [
                "held-out plants",
                "95 % CI at 100 % observed",
                "at 98 %",
                "at 95 %",
            ],
            "rows": rows,
        },
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backend-iters", type=int, default=10)
    p.add_argument("--backend-repeats", type=int, default=2)
    p.add_argument("--swing-particles", type=int, default=20)
    p.add_argument("--swing-iters", type=int, default=15)
    p.add_argument("--swing-plants", type=int, default=16)
    p.add_argument("--only", choices=("balance", "backends", "swingup", "wilson"))
    p.add_argument("--json", metavar="PATH")
    args = p.parse_args()
    values: dict[str, str] = {}
    tables: dict[str, Any] = {}
    sections = {
        "wilson": wilson_table,
        "balance": lambda: balance(values),
        "backends": lambda: backends(args.backend_iters, args.backend_repeats, values),
        "swingup": lambda: swingup(
            args.swing_particles, args.swing_iters, args.swing_plants, values
        ),
    }
    for name, section in sections.items():
        if args.only in (None, name):
            t0 = time.perf_counter()
            tables.update(section())
            print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
    for name, table in tables.items():
        print(f"\n{name}")
        for row in [table["columns"], *table["rows"]]:
            print("  " + " | ".join(str(c) for c in row))
    if args.json:
        if args.only and os.path.exists(args.json):  # one section re-measured: keep the rest
            with open(args.json) as fh:
                earlier = json.load(fh)
            tables = {**earlier["tables"], **tables}
            values = {**earlier["values"], **values}
        atomic_write_json(args.json, {"command": COMMAND, "tables": tables, "values": values})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
