"""Speed of robustness studies, measured in one run, as ratios against baselines of the
same run.

1. A Monte Carlo of ``cartpole-balance`` (10 s, 1 ms physics, 10 ms control, pid-smc)
   with per-sample true cart and pole masses, pole inertia and centre of mass, hinge and
   slider damping and Coulomb friction, through ``run_study`` (one engine call, per-run
   model fields), against the engine's closed loop on one shared model with the same
   batch size and thread count: the nominal model, and the nominal model with the
   samples' mean damping and friction (the same physics, one model). Target: at least
   0.7 of the nominal single-model throughput.
   The other ways of giving each run its own model are timed on a subset and scaled:
   one compiled ``MjModel`` per sample (``Batch.set_models``; compile time counted), and
   one engine call per sample (grouping by model).
2. The same kind of study (fewer samples, chunks of 100) on two local worker processes
   and on the two-worker Dask cluster of ``--dask-local``, start-up included. Target: the cluster
   within 25 % of the local workers.

Each configuration is timed twice (the cluster comparison three times), alternating, and
the faster time is kept.

``--json PATH`` writes the ratios for ``benchmarks/render_results.py`` (the docs' table
comes from ``docs/results/bench_study.json``), and as values the wall times the docs quote.

Usage: ``python benchmarks/bench_study.py [--samples 1000] [--cluster-samples 1000]
[--json PATH]``
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from smcsim import scenarios as sc
from smcsim.io import atomic_write_json
from smcsim.plants import mujoco_cartpole
from smcsim.plants.cartpole import CartPoleParams
from smcsim.plants.mjcf import build_spec
from smcsim.sim.engine import simulate
from smcsim.study import Study, run_study

VARY = (
    "true_cart_mass=*0.7:1.3",
    "true_pole_mass=*0.7:1.3",
    "true_pole_inertia=*0.7:1.3",
    "true_pole_com=*0.85:1.15",
    "true_hinge_damping=0:0.01",
    "true_slider_damping=0:0.1",
    "true_slider_friction=0:0.5",
    "true_hinge_friction=0:0.005",
)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def single_model(n: int, threads: int, overrides: dict) -> float:
    config = sc.load("cartpole-balance")
    setup = sc.build(config, "pid-smc", n=n, batch={k: np.full(n, v) for k, v in overrides.items()})
    spec = dataclasses.replace(
        setup.spec, plant=dataclasses.replace(setup.spec.plant, nthread=threads)
    )
    wall, _ = _timed(lambda: simulate(spec, setup.controller))
    return wall


def set_models(study: Study, ids: np.ndarray, threads: int) -> float:
    """One compiled model per sample, given to the batch with ``Batch.set_models``."""
    design = study.design()
    config = sc.load("cartpole-balance")
    t0 = time.perf_counter()
    models = []
    for i in ids:
        s = design.sample(int(i))
        params = CartPoleParams(
            s["true_cart_mass"],
            s["true_pole_mass"],
            s["true_pole_inertia"],
            s["true_pole_com"],
            hinge_damping=s["true_hinge_damping"],
        )
        spec = build_spec(params=params)
        spec.joint("slider").damping = [s["true_slider_damping"], 0.0, 0.0]
        spec.joint("slider").frictionloss = s["true_slider_friction"]
        spec.joint("hinge").frictionloss = s["true_hinge_friction"]
        models.append(spec.compile())
    setup = sc.build(config, "pid-smc", n=len(ids))
    plant = dataclasses.replace(setup.spec.plant, nthread=threads)
    original = mujoco_cartpole._Stepper.__init__

    def init(self, plant_, x0):
        original(self, plant_, x0)
        self.batch.set_models(models)
        self.batch.forward()

    mujoco_cartpole._Stepper.__init__ = init
    try:
        simulate(dataclasses.replace(setup.spec, plant=plant), setup.controller)
    finally:
        mujoco_cartpole._Stepper.__init__ = original
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--cluster-samples", type=int, default=1000)
    ap.add_argument("--json", metavar="PATH", help="write the ratios for the docs")
    args = ap.parse_args()
    n, threads = args.samples, os.cpu_count() or 1
    print(f"{n} samples of cartpole-balance (10 s), pid-smc, {threads} MuJoCo threads")
    study = Study("cartpole-balance", {}, ("pid-smc",), VARY, samples=n, seed=0, chunk=n)
    study.design()
    single_model(8, threads, {})  # warm the compiled law
    mean = {
        "true_hinge_damping": 0.005,
        "true_slider_damping": 0.05,
        "true_slider_friction": 0.25,
        "true_hinge_friction": 0.0025,
    }
    light = Study("cartpole-balance", {}, ("pid-smc",), VARY[:6], samples=n, seed=0, chunk=n)
    walls: dict[str, list[float]] = {}
    for _ in range(2):  # alternate, keep the faster of two: the machine's speed drifts
        walls.setdefault("base", []).append(single_model(n, threads, {}))
        walls.setdefault("same", []).append(single_model(n, threads, mean))
        wall, out = _timed(lambda: run_study(study, threads=threads))
        walls.setdefault("study", []).append(wall)
        walls.setdefault("light", []).append(_timed(lambda: run_study(light, threads=threads))[0])
    base, same_physics, wall, no_friction = (
        min(walls[k]) for k in ("base", "same", "study", "light")
    )
    wins = sum(r["success"] for r in out.rows)
    print(f"  engine, one nominal model          {base:7.2f} s  {n / base:7.1f} runs/s")
    print(
        f"  engine, one model with mean friction {same_physics:5.2f} s  "
        f"{n / same_physics:7.1f} runs/s"
    )
    print(
        f"  study, per-run model fields        {wall:7.2f} s  {n / wall:7.1f} runs/s "
        f"({wins}/{n} successes)"
    )
    print(
        f"  study, per-run masses and damping only {no_friction:5.2f} s  "
        f"{n / no_friction:7.1f} runs/s"
    )
    subset = np.arange(min(100, n))
    per_model = set_models(study, subset, threads) * n / subset.size
    one = Study("cartpole-balance", {}, ("pid-smc",), VARY, samples=20, seed=0, chunk=1)
    per_call, _ = _timed(lambda: run_study(one, threads=threads))
    per_call *= n / 20
    print(f"  per-sample compiled models (set_models), scaled {per_model:7.2f} s")
    print(f"  one engine call per sample, scaled              {per_call:7.2f} s")
    print(f"RATIO study / one nominal model throughput: {base / wall:.2f} (target >= 0.7)")
    print(f"RATIO study / one same-physics model throughput: {same_physics / wall:.2f}")
    print(f"RATIO study without friction / one nominal model throughput: {base / no_friction:.2f}")

    m = args.cluster_samples
    cstudy = Study("cartpole-balance", {}, ("pid-smc",), VARY, samples=m, seed=1, chunk=100)
    local, a = _timed(lambda: run_study(cstudy, workers=2))
    cluster, b = _timed(lambda: run_study(cstudy, dask_local=2))
    for _ in range(2):  # three of each, alternating, the faster kept
        local = min(local, _timed(lambda: run_study(cstudy, workers=2))[0])
        cluster = min(cluster, _timed(lambda: run_study(cstudy, dask_local=2))[0])
    same = a.rows == b.rows
    print(
        f"{m} samples in chunks of 100: 2 local processes {local:.2f} s, "
        f"2-worker Dask cluster {cluster:.2f} s (start-up included); rows identical: {same}"
    )
    print(f"RATIO Dask cluster / local workers wall time: {cluster / local:.2f} (target <= 1.25)")
    if args.json:
        rows = [
            ["study / one nominal model (throughput)", f"{base / wall:.2f}", "≥ 0.7"],
            [
                "study / one model with the samples' mean damping and friction",
                f"{same_physics / wall:.2f}",
                "",
            ],
            [
                "study without friction (masses, damping) / one nominal model",
                f"{base / no_friction:.2f}",
                "",
            ],
            [
                "2-worker Dask cluster (`--dask-local`) / 2 local processes, wall time with "
                f"start-up (rows identical: {'yes' if same else 'no'})",
                f"{cluster / local:.2f}",
                "≤ 1.25",
            ],
        ]
        table = {"columns": ["", "ratio", "target"], "rows": rows}
        command = "python benchmarks/bench_study.py --json docs/results/bench_study.json"
        values = {
            "study_s": f"{wall:.1f} s",
            "set_models_s": f"{per_model:.1f} s",
            "per_call_s": f"{per_call:.0f} s",
            "local_s": f"{local:.1f} s",
            "cluster_extra_s": f"{cluster - local:.1f} s",
        }
        data = {"command": command, "tables": {"ratios": table}, "values": values}
        atomic_write_json(args.json, data)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
