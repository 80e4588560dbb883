"""The swing-up tuned at the paper's budget, against its default gains: the swing-up time
on the tuning case and the held-out cases, and the success rate over the mismatch envelope.

``smcsim tune cartpole-swingup --seed 0`` (mpso, 50 x 90, cost ``swingup``), then the study
of ``benchmarks/robust_swingup.py``'s envelope (200 samples, seed 0, with sensor noise)
once with the tuned gains and once with the defaults. ``--json PATH`` writes the table
and the tuned gains for ``benchmarks/render_results.py``
(``docs/results/swingup_tuning.json``).

Usage: ``python benchmarks/swingup_tuning.py [--samples 200] [--json PATH]`` (about 4
minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import time

from smcsim import scenarios as sc
from smcsim.io import atomic_write_json
from smcsim.study import Study, run_study, summarize
from smcsim.study.envelopes import CARTPOLE_ENVELOPE, CARTPOLE_SENSOR_NOISE
from smcsim.tuning import tune
from smcsim.tuning.problem import default_params

COMMAND = "python benchmarks/swingup_tuning.py --json docs/results/swingup_tuning.json"
NAME = "cartpole-swingup"


def _case(overrides: dict) -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in overrides.items())


def _envelope(gains: dict, samples: int) -> tuple[str, dict]:
    """Success % [95 % CI] over the envelope with ``gains``, and the summary."""
    study = Study(
        NAME,
        {**dict(CARTPOLE_SENSOR_NOISE), **gains},
        ("swingup+pid-smc",),
        CARTPOLE_ENVELOPE,
        samples,
        seed=0,
    )
    out = run_study(study)
    summary = summarize(out.rows, out.design, study.controllers, sc.SCENARIOS[NAME].primary_metric)
    s = summary["swingup+pid-smc"]
    lo, hi = s["success_rate_95ci"]
    return f"{100 * s['success_rate']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]", s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200, help="envelope samples")
    ap.add_argument("--json", metavar="PATH", help="write the table for the docs")
    args = ap.parse_args()
    config = sc.load(NAME)
    t0 = time.perf_counter()
    report, _, _ = tune(config, "swingup", params=default_params("swingup"), seed=0, cost="swingup")
    wall = time.perf_counter() - t0
    print(f"tuned in {wall:.0f} s: {report['best_gains']}")
    val = report["validation"]
    rows = [
        [
            "the tuning case (hanging at rest)",
            f"{report['best_cost']:.2f}",
            f"{report['paper_cost']:.2f}",
        ]
    ]
    for case, tuned, default in zip(val["cases"], val["best"], val["paper"], strict=True):
        rows.append([_case(case), f"{tuned:.2f}", f"{default:.2f}"])
    tuned_rate, _ = _envelope(report["best_gains"], args.samples)
    default_rate, _ = _envelope({}, args.samples)
    rows.append(
        [
            f"success over the envelope, % [95 % CI] ({args.samples} samples)",
            tuned_rate,
            default_rate,
        ]
    )
    for row in rows:
        print(" | ".join(row))
    if args.json:
        gains = {k: f"{v:.3g}" for k, v in report["best_gains"].items()}
        values = {"wall_s": f"{wall:.0f} s", **{f"gain.{k}": v for k, v in gains.items()}}
        table = {"columns": ["case", "tuned (s)", "default gains (s)"], "rows": rows}
        atomic_write_json(
            args.json, {"command": COMMAND, "tables": {"cases": table}, "values": values}
        )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
