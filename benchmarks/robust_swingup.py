"""The swing-up over the mismatch envelope, before and after: success rate (95 % Wilson
interval) and swing-up time for each balance law, and the balance law alone.

Envelope, each uniform and independent: pole mass x[0.7, 1.3], centre-of-mass distance
x[0.85, 1.15], pole inertia x[0.7, 1.3], cart mass x[0.7, 1.3], hinge damping [0, 0.01]
N m s/rad, slider Coulomb friction [0, 0.5] N, motor gain x[0.85, 1.15], a control delay
of 0 or 1 period, sensor noise sigma 1e-3 on x and theta, 1e-2 on their rates; 200
samples, seed 0. The controller keeps the nominal model.

"Before" is the plain swing-up (:data:`smcsim.scenarios.cartpole.PLAIN_SWINGUP_SETTINGS`:
the model's energy, the balance law capturing alone) with the paper's law (no
anti-windup); "after" the default swing-up. Swing-up times are over the successful samples.

Usage: ``python benchmarks/robust_swingup.py [--samples 200] [--seed 0]`` (2 - 4 minutes on
2 cores).
"""

from __future__ import annotations

import argparse

from smcsim.scenarios.cartpole import PLAIN_SWINGUP_SETTINGS
from smcsim.study import Study, run_study, summarize
from smcsim.study.envelopes import CARTPOLE_ENVELOPE, CARTPOLE_SENSOR_NOISE

ENVELOPE = CARTPOLE_ENVELOPE
NOISE = dict(CARTPOLE_SENSOR_NOISE)
LAWS = ("pid-smc", "pid-smc-eq", "smc", "pid")
PLAIN = dict(PLAIN_SWINGUP_SETTINGS)
SETTINGS = {
    "before: plain swing-up, the paper's law (no anti-windup)": {**PLAIN, "anti_windup": "off"},
    "plain swing-up, anti-windup": PLAIN,
    "after: default swing-up": {},
    "default, the balance law capturing (swing_capture=law)": {"swing_capture": "law"},
    "default, the model's energy (swing_observer=off)": {"swing_observer": "off"},
}


def _fmt(x: float | None, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0, help="the study's seed (the samples drawn)")
    args = ap.parse_args()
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
        summary = summarize(out.rows, out.design, names, "final_max_abs_theta_rad")
        for name in names:
            s = summary[name]
            lo, hi = s["success_rate_95ci"]
            t = s["metrics"]["swingup_time_s"]
            print(
                f"| {label} | {name.removeprefix('swingup+')} | {100 * s['success_rate']:.1f} "
                f"[{100 * lo:.1f}, {100 * hi:.1f}] | {_fmt(t['median'])} / {_fmt(t['p95'])} |"
            )
    for label, overrides in (("before", {"anti_windup": "off"}), ("default", {})):
        study = Study(
            "cartpole-balance",
            {**NOISE, "force_limit": 10.0, **overrides},
            ("pid-smc",),
            ENVELOPE,
            args.samples,
            seed=args.seed,
        )
        out = run_study(study)
        s = summarize(out.rows, out.design, ("pid-smc",), "final_max_abs_error")["pid-smc"]
        lo, hi = s["success_rate_95ci"]
        print(
            f"| balance alone ({label}), cartpole-balance with 10 N | pid-smc | "
            f"{100 * s['success_rate']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}] | – |"
        )


if __name__ == "__main__":
    main()
