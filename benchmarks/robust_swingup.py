"""The swing-up over the mismatch envelope, the plain and the default one: success rate
(95 % Wilson interval) and swing-up time for each balance law, and the balance law alone.

Envelope, each uniform and independent: pole mass x[0.7, 1.3], centre-of-mass distance
x[0.85, 1.15], pole inertia x[0.7, 1.3], cart mass x[0.7, 1.3], hinge damping [0, 0.01]
N m s/rad, slider Coulomb friction [0, 0.5] N, motor gain x[0.85, 1.15], a control delay
of 0 or 1 period, sensor noise sigma 1e-3 on x and theta, 1e-2 on their rates; 200
samples, seed 0. The controller keeps the nominal model.

The plain swing-up is :data:`smcsim.scenarios.cartpole.PLAIN_SWINGUP_SETTINGS` (the
model's energy, the balance law capturing alone), with the paper's law (no anti-windup)
or the anti-windup. Swing-up times are over the successful samples. Beside the envelope
table: how each balance law's default swing-up fails (``failures``), and the default
swing-up and its two variants on the seeds the gains were chosen on (1 - 4) and on two
never used to choose them (10, 11) (``seeds``). ``--json PATH`` writes the tables for
``benchmarks/render_results.py`` (``docs/results/robust_swingup.json``).

Usage: ``python benchmarks/robust_swingup.py [--samples 200] [--seed 0] [--json PATH]``
(4 - 6 minutes on 2 cores).
"""

from __future__ import annotations

import argparse

import numpy as np

from smcsim.io import atomic_write_json
from smcsim.scenarios import SCENARIOS
from smcsim.scenarios.cartpole import PLAIN_SWINGUP_SETTINGS
from smcsim.study import Study, run_study, summarize
from smcsim.study.envelopes import CARTPOLE_ENVELOPE, CARTPOLE_SENSOR_NOISE

ENVELOPE = CARTPOLE_ENVELOPE
NOISE = dict(CARTPOLE_SENSOR_NOISE)
LAWS = ("pid-smc", "pid-smc-eq", "smc", "pid")
PLAIN = dict(PLAIN_SWINGUP_SETTINGS)
SETTINGS = {
    "the plain swing-up, the paper's law (no anti-windup)": {**PLAIN, "anti_windup": "off"},
    "the plain swing-up, anti-windup": PLAIN,
    "**the default swing-up**": {},
    "default, the balance law capturing (swing_capture=law)": {"swing_capture": "law"},
    "default, the model's energy (swing_observer=off)": {"swing_observer": "off"},
}


def _fmt(x: float | None, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _failures(rows, name: str) -> list[str]:
    """How the runs of ``name`` end: samples, successes, then the failed ones that left the
    track (or hit its end), did not hold the pole within 0.05 rad, or ended with the cart
    more than 0.1 m off centre (a run may do the last two at once)."""
    mine = [r for r in rows if r["controller"] == name]
    failed = [r for r in mine if not r["success"]]
    track = [r for r in failed if r["status"] == "left_track" or r.get("slider_limit_hit")]
    rest = [r for r in failed if r not in track]
    pole = [r for r in rest if not (r["final_max_abs_theta_rad"] or 0.0) < 0.05]
    cart = [r for r in rest if not (r["final_max_abs_cart_position_m"] or 0.0) < 0.1]
    return [str(len(mine)), str(len(mine) - len(failed)), *map(str, map(len, (track, pole, cart)))]


def _rate(summary: dict) -> str:
    lo, hi = summary["success_rate_95ci"]
    return f"{100 * summary['success_rate']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


def _times(rows, name: str) -> tuple[float | None, float | None]:
    """Median and 95th percentile of the swing-up time over the successful samples."""
    times = [r["swingup_time_s"] for r in rows if r["controller"] == name and r["success"]]
    if not times:
        return None, None
    return float(np.median(times)), float(np.percentile(times, 95))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0, help="the study's seed (the samples drawn)")
    ap.add_argument("--json", metavar="PATH", help="write the table for the docs")
    args = ap.parse_args()
    rows, failures, values = [], [], {}
    print("| setting | balance law | success % [95 % CI] | swing-up time median / p95 (s) |")
    print("|---|---|---|---|")
    for label, overrides in SETTINGS.items():
        names = tuple(f"swingup+{law}" for law in LAWS)
        study = Study(
            "cartpole-swingup",
            {**NOISE, **overrides},
            names,
            ENVELOPE,
            args.samples,
            seed=args.seed,
        )
        out = run_study(study)
        summary = summarize(out.rows, out.design, names, SCENARIOS[study.scenario].primary_metric)
        for name in names:
            s = summary[name]
            lo, hi = s["success_rate_95ci"]
            median, p95 = _times(out.rows, name)
            rows.append(
                [
                    label,
                    name.removeprefix("swingup+"),
                    f"{100 * s['success_rate']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]",
                    f"{_fmt(median)} / {_fmt(p95)}",
                ]
            )
            print("| " + " | ".join(rows[-1]) + " |")
            if not overrides:  # the default swing-up
                failures.append([name.removeprefix("swingup+"), *_failures(out.rows, name)])
                if name == "swingup+pid-smc":
                    values["default.success_pct"] = f"{100 * s['success_rate']:.1f} %"
                    values["default.wilson_low"] = f"{lo:.3f}"
    for label, overrides in (
        ("the balance law alone, the paper's law", {"anti_windup": "off"}),
        ("the balance law alone, anti-windup", {}),
    ):
        study = Study(
            "cartpole-balance",
            {**NOISE, "force_limit": 10.0, **overrides},
            ("pid-smc",),
            ENVELOPE,
            args.samples,
            seed=args.seed,
        )
        out = run_study(study)
        primary = SCENARIOS[study.scenario].primary_metric
        s = summarize(out.rows, out.design, ("pid-smc",), primary)["pid-smc"]
        lo, hi = s["success_rate_95ci"]
        rows.append(
            [
                f"{label} (`cartpole-balance`, 10 N limit)",
                "pid-smc",
                f"{100 * s['success_rate']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]",
                "–",
            ]
        )
        print("| " + " | ".join(rows[-1]) + " |")
    seeds = []
    for seed in (1, 2, 3, 4, 10, 11):
        row = [str(seed), "yes" if seed <= 4 else "no"]
        for overrides in ({}, {"swing_capture": "law"}, {"swing_observer": "off"}):
            study = Study(
                "cartpole-swingup",
                {**NOISE, **overrides},
                ("swingup+pid-smc",),
                ENVELOPE,
                args.samples,
                seed=seed,
            )
            out = run_study(study)
            primary = SCENARIOS[study.scenario].primary_metric
            row.append(
                _rate(
                    summarize(out.rows, out.design, study.controllers, primary)["swingup+pid-smc"]
                )
            )
        seeds.append(row)
        print("| " + " | ".join(row) + " |")
    if args.json:
        command = "python benchmarks/robust_swingup.py --json docs/results/robust_swingup.json"
        columns = [
            "setting",
            "balance law",
            "success % [95 % CI]",
            "swing-up time median / p95 (s)",
        ]
        failure_columns = [
            "balance law",
            "samples",
            "successes",
            "failed: left the track or hit its end",
            "failed: pole not within 0.05 rad",
            "failed: cart more than 0.1 m off centre",
        ]
        seed_columns = [
            "seed",
            "used to choose the gains",
            "default, success % [95 % CI]",
            "swing_capture=law",
            "swing_observer=off",
        ]
        tables = {
            "envelope": {"columns": columns, "rows": rows},
            "failures": {"columns": failure_columns, "rows": failures},
            "seeds": {"columns": seed_columns, "rows": seeds},
        }
        atomic_write_json(args.json, {"command": command, "tables": tables, "values": values})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
