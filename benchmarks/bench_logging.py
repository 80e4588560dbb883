"""Rerun logging cost of a 10 s cart-pole trace against simulating it, in one run.

Usage: python benchmarks/bench_logging.py [--repeat 5] [--json PATH]
Prints the best-of-N time to simulate one cart-pole-swingup run, to log its whole trace
(every entity of smcsim.viz.log_run) to an .rrd file, and to send the blueprint;
``--json PATH`` writes them for ``benchmarks/render_results.py``
(``docs/results/bench_logging.json``).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from smcsim import scenarios as sc
from smcsim import viz
from smcsim.io import atomic_write_json
from smcsim.sim.engine import simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", metavar="PATH", help="write the figures for the docs")
    args = parser.parse_args()
    config = sc.load("cartpole-swingup")
    setup = sc.build(config, "swingup")
    sim_times, log_times, blueprint_times = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat + 1):
            t0 = time.perf_counter()
            result = simulate(setup.spec, setup.controller)
            t1 = time.perf_counter()
            recording = viz.open_recording(rrd=Path(tmp) / f"run{k}.rrd")
            rec = recording.stream
            t2 = time.perf_counter()
            viz.log_run(rec, result, model=setup.plant.model)
            t3 = time.perf_counter()
            rec.send_blueprint(viz.blueprint("cartpole"))
            t4 = time.perf_counter()
            recording.close()
            if k:  # the first round warms up imports and compilation
                sim_times.append(t1 - t0)
                log_times.append(t3 - t2)
                blueprint_times.append(t4 - t3)
    sim, log, bp = min(sim_times), min(log_times), min(blueprint_times)
    print(f"simulate one 10 s cart-pole-swingup run  {sim * 1e3:8.1f} ms")
    print(f"log its trace to Rerun (send_columns)   {log * 1e3:8.1f} ms")
    print(f"send the blueprint (once per file)      {bp * 1e3:8.1f} ms")
    print(f"  trace logging / simulating            {log / sim:8.1%}  (target well under 10 %)")
    print(f"  with the blueprint                    {(log + bp) / sim:8.1%}")
    if args.json:
        rows = [
            ["simulate one 10 s `cartpole-swingup` run", f"{sim * 1e3:.0f} ms", ""],
            [
                "log its trace to Rerun (`send_columns`) / simulating it",
                f"{log / sim:.1%}",
                "well under 10 %",
            ],
            ["the same with the blueprint (sent once per file)", f"{(log + bp) / sim:.1%}", ""],
        ]
        table = {"columns": ["", "measured", "target"], "rows": rows}
        command = "python benchmarks/bench_logging.py --json docs/results/bench_logging.json"
        atomic_write_json(args.json, {"command": command, "tables": {"cost": table}})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
