"""The balance laws against delay, and how quiet each balance is after a swing-up.

- ``delay``: the largest control delay (whole periods, 0 - 5) each law balances
  ``cartpole-balance`` through with the paper's gains (``dist=none``: under the paper's
  ``d = 10 sin t`` only PID-SMC balances at all) and our super-twisting and discrete
  reaching laws with their default gains, without and with ``delay_comp=on``;
  "balances" is the scenario's success, checked at every delay up to it.
- ``quiet``: a 10 s swing-up from hanging through ``make_policy`` (seed 0's perturbed
  start) on our model and every model of ``smcsim.models.foreign``: the energy pump
  (``swingup_mode=energy``) with the scenarios' balance law (pid-smc), our reaching laws
  on it, and the LQR kept after capture (``balance_law=lqr``, with the capture's weights
  and with a ten times stiffer cart, ``lqr_q_x = 30``, ``balance_design=weights``, and
  designed from the model, ``balance_design=model``), then ``make_policy``'s defaults
  (the plan, the LQR designed from the model): over the last 3 s, the mean ``|F|`` in %
  of the actuator's limit and ``theta``'s peak-to-peak (targets: at most 1 % and
  0.005 rad), and whether the swing-up's success criterion holds.
- ``long-pole``: each of those balances' swing-up time on the foreign 1 m pole over nine
  perturbed starts (seeds 0 - 8; the time target is a median of at most 2.5 s) and on how
  many of them the quiet target holds.

``--json PATH`` writes the tables for ``benchmarks/render_results.py``
(``docs/results/balance_laws.json``).

Usage: ``python benchmarks/balance_laws.py [--json PATH]`` (about 6 minutes on 2 cores).
"""

from __future__ import annotations

import argparse

import numpy as np

from smcsim import scenarios as sc
from smcsim.adapters.policy import make_policy, run_policy
from smcsim.cli.run import LAW_VARIANTS
from smcsim.control.controllers import CONTROLLERS
from smcsim.io import atomic_write_json
from smcsim.models.foreign import NAMES, foreign_models, hanging_state, swingup_outcome
from smcsim.plants.cartpole import wrap_angle
from smcsim.plants.mjcf import build_model, read_cartpole

COMMAND = "python benchmarks/balance_laws.py --json docs/results/balance_laws.json"
DELAYS = range(6)
# (label, controller, overrides) of the delay table
DELAY_LAWS = [
    *((law, law, {}) for law in CONTROLLERS),
    *((f"{law} ({reaching})", law, {"reaching_law": reaching}) for law, reaching in LAW_VARIANTS),
]
# (label, make_policy's settings) of the quiet tables: each balance after the energy
# pump, then make_policy's defaults (the plan, the LQR designed from the model)
PUMP = {"swingup_mode": "energy"}
BALANCES = [
    ("pid-smc (the scenarios')", {**PUMP, "balance_law": "pid-smc"}),
    (
        "pid-smc (super-twisting)",
        {**PUMP, "balance_law": "pid-smc", "gains": {"reaching_law": "super-twisting"}},
    ),
    (
        "pid-smc (discrete)",
        {**PUMP, "balance_law": "pid-smc", "gains": {"reaching_law": "discrete"}},
    ),
    ("lqr, the capture's weights", {**PUMP, "balance_law": "lqr", "balance_design": "weights"}),
    (
        "lqr, lqr_q_x = 30",
        {**PUMP, "balance_law": "lqr", "balance_design": "weights", "gains": {"lqr_q_x": 30.0}},
    ),
    ("lqr, designed from the model", {**PUMP, "balance_law": "lqr"}),
    ("plan, then lqr designed from the model (make_policy's defaults)", {}),
]


def survives(law: str, overrides: dict, compensate: bool) -> str:
    """The largest delay up to which every delay balances, ``–`` if none does."""
    best = "–"
    for delay in DELAYS:
        settings = {**overrides, "dist": "none", "delay_periods": delay}
        if compensate:
            settings["delay_comp"] = "on"
        config = sc.load("cartpole-balance", settings)
        if not sc.scenario_metrics(config, sc.run(config, law))["success"]:
            break
        best = str(delay)
    return best


def swing_up(model, settings: dict, names: dict, seed: int) -> dict:
    """One 10 s swing-up through ``make_policy`` with ``settings``: success, time, and over
    the last 3 s the mean ``|F|`` (% of the limit) and ``theta``'s peak-to-peak."""
    geometry = read_cartpole(model, **names)
    policy = make_policy(model, "swingup", control_period=0.01, **settings, **names)
    qpos, qvel = hanging_state(model, geometry, np.random.default_rng(seed))
    out = run_policy(model, policy, duration=10.0, qpos0=qpos, qvel0=qvel)
    up, success = swingup_outcome(out, geometry.track_limit)
    last = out["time"] >= out["time"][-1] - 3.0
    mean_u = 100 * np.mean(np.abs(out["force"][last])) / geometry.force_limit
    ptp = float(np.ptp(wrap_angle(out["state"][last, 1])))
    quiet = mean_u <= 1.0 and ptp <= 0.005 and success
    return {"up": up, "success": success, "mean_u": mean_u, "ptp": ptp, "quiet": quiet}


def quiet_row(model, label: str, balance: tuple, names: dict) -> list[str]:
    name, settings = balance
    r = swing_up(model, settings, names, 0)
    return [
        label,
        name,
        "yes" if r["success"] else "no",
        "never" if r["up"] is None else f"{r['up']:.2f}",
        f"{r['mean_u']:.2g}",
        f"{r['ptp']:.2g}",
        "met" if r["quiet"] else "missed",
    ]


def long_pole_row(model, balance: tuple) -> list[str]:
    name, settings = balance
    runs = [swing_up(model, settings, NAMES, seed) for seed in range(9)]
    times = [r["up"] if r["up"] is not None else np.inf for r in runs]
    median = float(np.median(times))
    return [
        name,
        f"{sum(r['success'] for r in runs)}/9",
        f"{median:.2f}",
        "met" if median <= 2.5 else "missed",
        f"{sum(r['quiet'] for r in runs)}/9",
        f"{max(r['ptp'] for r in runs):.2g}",
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="PATH", help="write the tables for the docs")
    args = ap.parse_args()
    delay_rows = []
    for label, law, overrides in DELAY_LAWS:
        row = [label, survives(law, overrides, False), survives(law, overrides, True)]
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
        for balance in BALANCES:
            quiet_rows.append(quiet_row(model, label, balance, names))
            print(" | ".join(quiet_rows[-1]), flush=True)
    long_pole = foreign_models()["long-geared-rk4"]
    long_rows = []
    for balance in BALANCES:
        long_rows.append(long_pole_row(long_pole, balance))
        print(" | ".join(long_rows[-1]), flush=True)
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
            "long-pole": {
                "columns": [
                    "balance law",
                    "success",
                    "median swing-up time (s)",
                    "time target (≤ 2.5 s)",
                    "quiet target held",
                    "largest θ peak-to-peak, last 3 s (rad)",
                ],
                "rows": long_rows,
            },
        }
        atomic_write_json(args.json, {"command": COMMAND, "tables": tables})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
