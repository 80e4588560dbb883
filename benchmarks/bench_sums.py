"""A tuner's cost from the compiled loop's running sums against the cost from a trace,
measured in one run on the longest episode of the scenarios (``tank-leak`` as it stands:
1200 s at 0.01 s, 120 000 control periods a run).

- 50 gain sets on the nominal tank (a nominal tuning call at the paper's population): the
  trace, then the cost in numpy (what the tuner did before), against the loop's sums
  (``smcsim.sim.engine.simulate_sums``, what it does now); the costs must agree.
- 50 gain sets x 8 plants (a robust tuning call): the trace it would need, against the
  trace limit, and the summed call's wall time.

``--json PATH`` writes the figures for ``benchmarks/render_results.py``
(``docs/results/bench_sums.json``). Run it with nothing else on the machine.

Usage: ``python benchmarks/bench_sums.py [--json PATH]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from smcsim import scenarios as sc
from smcsim.io import atomic_write_json
from smcsim.result import SIGNALS
from smcsim.sim import engine
from smcsim.sim.engine import simulate, simulate_sums
from smcsim.sim.sums import row_sums
from smcsim.tuning.cap import quadratic_cost

COMMAND = "python benchmarks/bench_sums.py --json docs/results/bench_sums.json"
WEIGHTS = {"effort": 7.93e-07, "chatter": 3.07e-4}  # task_weights of the 1200 s scenario


def _gains(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"ki": rng.uniform(1.0, 8.0, n), "k": rng.uniform(0.5, 5.0, n)}


def _traced_cost(config, setup) -> tuple[np.ndarray, float]:
    t0 = time.perf_counter()
    r = simulate(setup.spec, setup.controller)
    dt = r.control_period
    cost = quadratic_cost(r.error, r.applied, dt, effort=WEIGHTS["effort"])
    late = r.time >= config["transient"]
    cost = cost + WEIGHTS["chatter"] * row_sums(np.abs(np.diff(r.applied[:, late], axis=1)))
    return cost, time.perf_counter() - t0


def _summed_cost(config, setup) -> tuple[np.ndarray, float]:
    t0 = time.perf_counter()
    s = simulate_sums(setup.spec, setup.controller, late=float(config["transient"]))
    cost = s.ise + WEIGHTS["effort"] * s.effort + WEIGHTS["chatter"] * s.chatter
    return cost, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    config = sc.load("tank-leak")
    nominal = sc.build(config, "pid-smc", n=50, batch=_gains(50, 0))
    _summed_cost(config, sc.build(config, "pid-smc", n=2, batch=_gains(2, 1)))  # compile
    _traced_cost(config, sc.build(config, "pid-smc", n=2, batch=_gains(2, 1)))
    traced, t_traced = _traced_cost(config, nominal)
    summed, t_summed = _summed_cost(config, nominal)
    gap = float(np.max(np.abs(summed - traced) / np.abs(traced)))
    print(f"50 gain sets, traced then numpy   {t_traced:6.2f} s")
    print(f"50 gain sets, summed in the loop  {t_summed:6.2f} s  ({t_traced / t_summed:.1f}x)")
    print(f"largest relative cost difference  {gap:.1e}")
    gains = {k: np.repeat(v, 8) for k, v in _gains(50, 0).items()}
    plants = np.tile(np.linspace(0.8, 1.2, 8) * config["discharge"], 50)
    robust = sc.build(config, "pid-smc", n=400, batch={**gains, "true_discharge": plants})
    nx = robust.spec.x0.shape[1]
    need = 8 * 400 * robust.spec.nt * (nx + len(SIGNALS) + 1) / 2**30
    limit = engine.MAX_TRACE_BYTES / 2**30
    _, t_robust = _summed_cost(config, robust)
    print(f"50 x 8 plants: a trace needs {need:.1f} GiB (limit {limit:.0f} GiB)")
    print(f"50 x 8 plants, summed in the loop {t_robust:6.2f} s")
    if args.json:
        rows = [
            ["50 gain sets, nominal tank: trace, then the cost in numpy", f"{t_traced:.2f} s", ""],
            [
                "50 gain sets, nominal tank: sums in the compiled loop",
                f"{t_summed:.2f} s",
                f"{t_traced / t_summed:.1f}x faster; "
                + ("the same costs" if gap == 0 else f"costs agree to {gap:.0e}"),
            ],
            [
                "50 gain sets x 8 plants (a robust call)",
                f"{t_robust:.1f} s summed",
                f"a trace would need {need:.1f} GiB, over the {limit:.0f} GiB limit",
            ],
        ]
        atomic_write_json(
            args.json,
            {
                "command": COMMAND,
                "tables": {"sums": {"columns": ["tank-leak, 1200 s", "wall", ""], "rows": rows}},
                "values": {
                    "sums.ratio": f"{t_traced / t_summed:.1f}",
                    "sums.trace_gib": f"{need:.1f}",
                    "sums.robust_s": f"{t_robust:.1f}",
                },
            },
        )


if __name__ == "__main__":
    main()
