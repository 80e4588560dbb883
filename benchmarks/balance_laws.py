"""The balance laws against delay, and how quiet each balance is after a swing-up.

- ``delay``: the largest control delay (whole periods, 0 - 5) each law balances
  ``cartpole-balance`` through with the paper's gains (``dist=none``: under the paper's
  ``d = 10 sin t`` only PID-SMC balances at all), without and with ``delay_comp=on``;
  "balances" is the scenario's success, checked at every delay up to it.
- ``quiet``: a 10 s swing-up from hanging through ``make_policy`` (default settings, seed
  0's perturbed start) on our model and every model of ``smcsim.models.foreign``, with
  the default balance law (pid-smc) and with the LQR kept after capture
  (``balance_law=lqr``): over the last 3 s, the mean ``|F|`` in % of the actuator's limit
  and ``theta``'s peak-to-peak (targets: at most 1 % and 0.005 rad), and whether the
  swing-up's success criterion holds.

``--json PATH`` writes the tables for ``benchmarks/render_results.py``
(``docs/results/balance_laws.json``).

Usage: ``python benchmarks/balance_laws.py [--json PATH]`` (about 3 minutes on 2 cores).
"""

from __future__ import annotations

import argparse

import numpy as np

from smcsim import scenarios as sc
from smcsim.adapters.policy import make_policy, run_policy
from smcsim.control.controllers import CONTROLLERS
from smcsim.io import atomic_write_json
from smcsim.models.foreign import NAMES, foreign_models, hanging_state, swingup_outcome
from smcsim.plants.cartpole import wrap_angle
from smcsim.plants.mjcf import build_model, read_cartpole

COMMAND = "python benchmarks/balance_laws.py --json docs/results/balance_laws.json"
DELAYS = range(6)


def survives(law: str, compensate: bool) -> str:
    """The largest delay up to which every delay balances, ``–`` if none does."""
    best = "–"
    for delay in DELAYS:
        overrides = {"dist": "none", "delay_periods": delay}
        if compensate:
            overrides["delay_comp"] = "on"
        config = sc.load("cartpole-balance", overrides)
        if not sc.scenario_metrics(config, sc.run(config, law))["success"]:
            break
        best = str(delay)
    return best


def quiet(model, label: str, law: str, names: dict) -> list[str]:
    geometry = read_cartpole(model, **names)
    policy = make_policy(model, "swingup", control_period=0.01, balance_law=law, **names)
    qpos, qvel = hanging_state(model, geometry, np.random.default_rng(0))
    out = run_policy(model, policy, duration=10.0, qpos0=qpos, qvel0=qvel)
    up, success = swingup_outcome(out, geometry.track_limit)
    last = out["time"] >= out["time"][-1] - 3.0
    limit = geometry.force_limit
    mean_u = 100 * np.mean(np.abs(out["force"][last])) / limit
    ptp = float(np.ptp(wrap_angle(out["state"][last, 1])))
    met = "met" if mean_u <= 1.0 and ptp <= 0.005 and success else "missed"
    return [
        label,
        law,
        "yes" if success else "no",
        "never" if up is None else f"{up:.2f}",
        f"{mean_u:.2g}",
        f"{ptp:.2g}",
        met,
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="PATH", help="write the tables for the docs")
    args = ap.parse_args()
    delay_rows = []
    for law in CONTROLLERS:
        row = [law, survives(law, False), survives(law, True)]
        delay_rows.append(row)
        print(" | ".join(row), flush=True)
    models = {
        "ours (the shipped MJCF, ±1.5 m, 10 N)": (
            build_model(track_limit=1.5, force_limit=10.0),
            {},
        ),
        **{name: (model, NAMES) for name, model in foreign_models().items()},
    }
    quiet_rows = []
    for label, (model, names) in models.items():
        for law in ("pid-smc", "lqr"):
            quiet_rows.append(quiet(model, label, law, names))
            print(" | ".join(quiet_rows[-1]), flush=True)
    if args.json:
        tables = {
            "delay": {
                "columns": [
                    "law",
                    "largest delay balanced (periods)",
                    "with delay_comp=on",
                ],
                "rows": delay_rows,
            },
            "quiet": {
                "columns": [
                    "model",
                    "balance law",
                    "success",
                    "swing-up time (s)",
                    "mean \\|F\\|, last 3 s (% of limit)",
                    "θ peak-to-peak, last 3 s (rad)",
                    "target (≤ 1 %, ≤ 0.005 rad, success)",
                ],
                "rows": quiet_rows,
            },
        }
        atomic_write_json(args.json, {"command": COMMAND, "tables": tables})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
