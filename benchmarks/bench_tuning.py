"""Speed of tuning at the paper's budget (50 particles x 90 iterations), measured in one run.

- ``vdp-track``: the whole ``smcsim tune`` command in a fresh process with an empty numba
  cache, so the time includes start-up and compilation (target: under 5 s).
- ``cartpole-balance`` (10 s episodes, 1 ms physics, 10 ms control, MuJoCo): the tuning
  run's wall time (capped, as ``smcsim tune`` runs it: a point that cannot beat its
  particle's best stops early) beside the same run with every point evaluated in full
  (``--no-cap``; it must find the same gains) and 90 batched closed-loop calls of the
  engine alone on the same batch of 50 (target: under 40 s, close to the engine's own
  throughput), and the optimiser's share of the wall time (target: under 5 %).

``--json PATH`` writes the figures for ``benchmarks/render_results.py``
(``docs/results/bench_tuning.json``). Run it with nothing else on the machine.

Usage: ``python benchmarks/bench_tuning.py [--scenario-iters N] [--json PATH]`` (``N < 90``
for a quick look).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import smcsim
from smcsim.io import atomic_write_json
from smcsim.sim.engine import simulate
from smcsim.tuning import tune

PARAMS = ["kp", "ki", "kd", "k", "ksc"]
COMMAND = "python benchmarks/bench_tuning.py --json docs/results/bench_tuning.json"


def vdp_command(iters: int) -> tuple[float, float, dict]:
    """Wall time of the command with an empty numba cache, then again with it warm."""
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "t.json")
        env = {**os.environ, "NUMBA_CACHE_DIR": os.path.join(tmp, "numba")}
        cmd = [
            sys.executable,
            "-m",
            "smcsim.cli",
            "tune",
            "vdp-track",
            "--iters",
            str(iters),
            "--json",
            out,
        ]
        for _ in range(2):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
            walls.append(time.perf_counter() - t0)
        with open(out) as fh:
            return walls[0], walls[1], json.load(fh)


def cartpole(iters: int) -> tuple[float, float, dict]:
    config = smcsim.load("cartpole-balance")
    setup = smcsim.build(config, "pid-smc", n=50, batch={"kp": np.full(50, 105.0)})
    simulate(setup.spec, setup.controller)  # warm up
    calls = []
    for _ in range(3):
        t0 = time.perf_counter()
        simulate(setup.spec, setup.controller)
        calls.append(time.perf_counter() - t0)
    engine = min(calls) * iters
    walls, reports = [], []
    for cap in (True, False):
        t0 = time.perf_counter()
        report, _, _ = tune(config, "pid-smc", params=PARAMS, iters=iters, validation=[], cap=cap)
        walls.append(time.perf_counter() - t0)
        reports.append(report)
    if reports[0]["best_gains"] != reports[1]["best_gains"]:
        raise SystemExit("capped and full tuning runs found different gains")
    return walls, engine, reports


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario-iters", type=int, default=90)
    parser.add_argument("--json", metavar="PATH", help="write the figures for the docs")
    args = parser.parse_args()
    iters = args.scenario_iters
    print(f"paper budget: 50 particles x {iters} iterations = {50 * iters} episodes")
    cold, warm, vdp_report = vdp_command(iters)
    print(f"vdp-track, whole command, empty numba cache (compiles)   {cold:6.2f} s  (target < 5 s)")
    print(f"vdp-track, whole command, numba cache warm               {warm:6.2f} s")
    print(
        f"  the tuning loop itself                                 "
        f"{vdp_report['wall_time_s']:6.2f} s"
    )
    print(
        f"  optimiser share of the tuning loop                     "
        f"{100 * vdp_report['optimizer_time_fraction']:5.2f} %"
    )
    (wall, full), engine, (report, full_report) = cartpole(iters)
    print(
        f"cartpole-balance, tuning run (capped, the default)       {wall:6.2f} s  (target < 40 s)"
    )
    share = 100 * report["capping"]["periods_simulated_fraction"]
    stopped = report["capping"]["points_stopped_early"]
    print(
        f"  control periods simulated                              {share:5.1f} %  "
        f"({stopped} points stopped at their bound)"
    )
    print(
        f"  the same run, every point in full (--no-cap)           {full:6.2f} s  "
        "(same gains found)"
    )
    print(f"  the engine alone, {iters} calls of 50 runs, paper gains    {engine:6.2f} s")
    print(
        f"  engine time / full tuning time                         {engine / full:6.2f}"
        "  (> 1: runs that diverge stop early)"
    )
    print(
        f"  optimiser share of the wall time (capped, full)        "
        f"{100 * report['optimizer_time_fraction']:5.2f} %, "
        f"{100 * full_report['optimizer_time_fraction']:.2f} %  (target < 5 %)"
    )
    if args.json:
        vdp_share = 100 * vdp_report["optimizer_time_fraction"]
        rows = [
            [
                "`smcsim tune vdp-track`, whole command, empty numba cache (compiles)",
                f"{cold:.2f} s",
                "< 5 s: " + ("met" if cold < 5 else "missed"),
            ],
            [
                "the same with numba's cache warm",
                f"{warm:.2f} s (tuning loop {vdp_report['wall_time_s']:.2f} s)",
                "",
            ],
            [
                "`cartpole-balance` tuning run, as the command runs it (capped)",
                f"{wall:.2f} s",
                "< 40 s: " + ("met" if wall < 40 else "missed"),
            ],
            [
                "control periods that run simulated",
                f"{share:.1f} % ({stopped} of {50 * iters} points stopped at their bound)",
                "",
            ],
            [
                "the same run with every point in full (`--no-cap`; the same gains, checked)",
                f"{full:.2f} s",
                "",
            ],
            [
                f"the engine alone, {iters} calls of the same 50-run batch, the paper's gains",
                f"{engine:.2f} s",
                "",
            ],
            [
                "optimiser's share of the wall time (Van der Pol / cart-pole capped / in full)",
                f"{vdp_share:.2f} % / {100 * report['optimizer_time_fraction']:.2f} % / "
                f"{100 * full_report['optimizer_time_fraction']:.2f} %",
                "< 5 %",
            ],
        ]
        table = {"columns": ["", "measured", "target"], "rows": rows}
        values = {"periods_simulated": f"{share:.1f} %"}
        data = {"command": COMMAND, "tables": {"speed": table}, "values": values}
        atomic_write_json(args.json, data)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
