"""Engine speed, measured side by side in one run; prints ratios, asserts nothing.

1. Closed-loop cart-pole (50 runs, 10 s, 1 ms physics, 10 ms control, pid-smc) against
   open-loop ``mujoco.rollout`` of the same model, batch and steps, same thread count.
2. Van der Pol (50 runs, 10 s, pid-smc) against a ``scipy.integrate.solve_ivp`` loop over
   the same 50 runs (the same law inside the right-hand side, continuous time, RK45).

``--json PATH`` writes the figures for ``benchmarks/render_results.py`` (the docs' table
comes from ``docs/results/bench_engine.json``).

Usage: python benchmarks/bench_engine.py [--repeat 5] [--json PATH]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import mujoco
import numpy as np
from mujoco import rollout
from scipy.integrate import solve_ivp

from smcsim import scenarios as sc
from smcsim.io import atomic_write_json
from smcsim.sim.engine import simulate

N = 50


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def cartpole(repeat: int, nthread: int) -> tuple[float, float, float]:
    """Episodes/s: closed loop without and with d = 10 sin t, and open-loop rollout."""
    theta0 = np.linspace(-0.2, 0.2, N)
    setups = []
    for overrides in ({"duration": 10.0, "dist": "none"}, {"duration": 10.0}):
        setup = sc.build(
            sc.load("cartpole-balance", overrides), "pid-smc", n=N, batch={"theta0": theta0}
        )
        plant = replace(setup.spec.plant, nthread=nthread)
        setups.append(replace(setup, spec=replace(setup.spec, plant=plant)))
    model = setups[0].plant.model

    def closed_loop(setup=setups[0]):
        simulate(setup.spec, setup.controller)

    def closed_loop_sine():
        closed_loop(setups[1])

    datas = [mujoco.MjData(model) for _ in range(nthread)]
    state0 = np.zeros((N, mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    nstep = 10_000
    control = np.zeros((N, nstep, model.nu))
    out = np.empty((N, nstep, state0.shape[1]))

    def open_loop():
        rollout.rollout(model, datas, state0, control, state=out, persistent_pool=nthread > 1)

    closed_loop()
    open_loop()
    # interleaved so that drifts in machine speed hit all three alike
    times: dict[str, list[float]] = {"quiet": [], "sine": [], "open": []}
    for _ in range(repeat):
        times["quiet"].append(best_of(closed_loop, 1))
        times["open"].append(best_of(open_loop, 1))
        times["sine"].append(best_of(closed_loop_sine, 1))
    return N / min(times["quiet"]), N / min(times["sine"]), N / min(times["open"])


def vdp(repeat: int) -> tuple[float, float, float]:
    """Episodes/s: compiled closed loop, the same in Python/numpy, and a solve_ivp loop."""
    config = sc.load("vdp-track", {"duration": 10.0})
    x10 = np.linspace(0.0, 0.1, N)
    setup = sc.build(config, "pid-smc", n=N, batch={"x10": x10})

    def engine(compiled=None):
        simulate(setup.spec, setup.controller, compiled=compiled)

    def engine_numpy():
        engine(compiled=False)

    kp, ki, kd, k, ksc, alpha, phi = 105.0, 8.0, 0.8, 35.0, 1.5, 0.5, 0.5

    def rhs(t, x):
        p, v, z = x
        r, rd, rdd = 0.1 * np.sin(t), 0.1 * np.cos(t), -0.1 * np.sin(t)
        e, ed = r - p, rd - v
        s = kp * e + kd * ed + ki * z
        f = -2 * p + 3 * (1 - p * p) * v
        u = (
            ki * e
            + kp * ed
            + kd * (rdd - f)
            + k * s
            + ksc * abs(s) ** alpha * min(max(s / phi, -1), 1)
        ) / kd
        return [v, f + u + 10 * np.sin(t), e]

    def scipy_loop():
        for x in x10:
            solve_ivp(rhs, (0, 10), [x, 0.0, 0.0])

    engine()
    return (
        N / best_of(engine, repeat),
        N / best_of(engine_numpy, repeat),
        N / best_of(scipy_loop, max(1, repeat - 1)),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument(
        "--threads",
        default=f"1,{os.cpu_count() or 1}",
        help="comma-separated thread counts (default: 1 and all CPUs)",
    )
    parser.add_argument("--json", metavar="PATH", help="write the figures for the docs")
    args = parser.parse_args()
    print(f"batch: {N} runs of 10 s, best of {args.repeat}")
    threads = sorted({int(v) for v in args.threads.split(",")})
    ratios: dict[int, tuple[float, float]] = {}
    for nthread in threads:
        quiet, sine, base = cartpole(args.repeat, nthread)
        ratios[nthread] = (quiet / base, sine / base)
        print(f"[{nthread} thread{'s' if nthread > 1 else ''}]")
        print(f"cart-pole closed loop, no disturbance  {quiet:8.1f} episodes/s")
        print(f"cart-pole closed loop, d = 10 sin t    {sine:8.1f} episodes/s")
        print(f"mujoco.rollout, open loop             {base:8.1f} episodes/s")
        print(f"  ratio closed/open, no disturbance   {quiet / base:8.2f}  (target >= 0.8)")
        print(f"  ratio closed/open, d = 10 sin t     {sine / base:8.2f}")
    ours, numpy_loop, base = vdp(args.repeat)
    print(f"Van der Pol engine, compiled loop     {ours:8.1f} episodes/s")
    print(f"Van der Pol engine, numpy loop        {numpy_loop:8.1f} episodes/s")
    print(f"solve_ivp loop                        {base:8.1f} episodes/s")
    print(f"  ratio compiled/scipy                {ours / base:8.1f}  (target >= 50)")
    print(f"  ratio numpy/scipy                   {numpy_loop / base:8.1f}")
    if args.json:
        write_json(args, threads, ratios, ours, numpy_loop, base)


def write_json(args, threads, ratios, ours: float, numpy_loop: float, base: float) -> None:
    """The ratios as the docs' table (``benchmarks/render_results.py``)."""
    heads = [f"{t} thread{'s' if t > 1 else ''}" for t in threads]
    rows = [
        [
            "closed-loop cart-pole / open-loop `mujoco.rollout`, 50 runs × 10 s",
            *(f"{ratios[t][0]:.2f}" for t in threads),
            "≥ 0.8",
        ],
        [
            "same with `d = 10 sin t` (per-substep disturbance)",
            *(f"{ratios[t][1]:.2f}" for t in threads),
            "",
        ],
        [
            f"Van der Pol engine / `solve_ivp` loop, 50 runs × 10 s ({ours:,.0f} episodes/s)",
            *(f"{ours / base:.0f}" if t == threads[-1] else "" for t in threads),
            "≥ 50",
        ],
        [
            "same, every period in Python/numpy (`compiled=False`)",
            *(f"{numpy_loop / base:.1f}" if t == threads[0] else "" for t in threads),
            "",
        ],
    ]
    data = {
        "command": "python benchmarks/bench_engine.py --json docs/results/bench_engine.json",
        "machine": f"{os.cpu_count()} CPUs",
        "tables": {"ratios": {"columns": ["", *heads, "target"], "rows": rows}},
    }
    atomic_write_json(args.json, data)
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
