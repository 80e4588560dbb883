"""Swing-up figures: our model from rest and over perturbed hanging starts, the plain
swing-up beside it, and the foreign MuJoCo cart-poles through ``make_policy`` (its
defaults: the plan made on each model, then the LQR designed from it).

Each perturbed start moves theta = pi, x, and both rates by N(0, 0.05 rad), N(0, 0.05 m),
N(0, 0.1 rad/s), N(0, 0.05 m/s). Prints success count and swing-up time min/median/max;
``--json PATH`` writes the table for ``benchmarks/render_results.py``
(``docs/results/swingup_figures.json``).

Usage: ``python benchmarks/swingup_figures.py [--seeds 20] [--json PATH]``
"""

from __future__ import annotations

import argparse

import numpy as np

from smcsim import scenarios as sc
from smcsim.adapters.policy import make_policy, run_policy
from smcsim.io import atomic_write_json
from smcsim.models.foreign import (
    NAMES,
    foreign_models,
    hanging_state,
    perturbed_hanging,
    swingup_outcome,
)
from smcsim.plants.mjcf import read_cartpole
from smcsim.scenarios.cartpole import PLAIN_SWINGUP_SETTINGS

COMMAND = "python benchmarks/swingup_figures.py --json docs/results/swingup_figures.json"
COLUMNS = ["case", "success", "swing-up time min / median / max (s)", "max \\|x\\| (m)"]

FOREIGN = dict(
    zip(
        (
            "1 m pole, geared ctrl +-1 x 10, +-1.8 m, 10 ms RK4",
            "hinge reversed, 0.6 m, 2 ms Euler",
            "hanging at qpos 0, damped, 2 ms implicitfast",
        ),
        foreign_models().values(),
        strict=True,
    )
)


def summary(
    label: str, times: list[float | None], successes: int, n: int, max_x: float | None = None
) -> list[str]:
    """A table row: successes out of ``n``, the swing-up times, the cart's largest travel."""
    done = np.array([t for t in times if t is not None])
    if not done.size:
        span = "never"
    elif n == 1:
        span = f"{done[0]:.2f}"
    else:
        span = f"{done.min():.2f} / {np.median(done):.2f} / {done.max():.2f}"
    row = [label, f"{successes}/{n}", span, "" if max_x is None else f"{max_x:.2f}"]
    print(" | ".join(row))
    return row


def from_rest(label: str, overrides: dict) -> list[str]:
    """``smcsim run cartpole-swingup`` from hanging at rest, with ``overrides``."""
    config = sc.load("cartpole-swingup").with_overrides(overrides)
    m = sc.scenario_metrics(config, sc.run(config))
    return summary(label, [m["swingup_time_s"]], int(m["success"]), 1, m["max_abs_cart_position_m"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--json", metavar="PATH", help="write the table for the docs")
    args = parser.parse_args()
    n = args.seeds
    rows = [
        from_rest("ours, from rest (θ = π)", {}),
        from_rest(
            "plain swing-up (`PLAIN_SWINGUP_SETTINGS`), from rest", dict(PLAIN_SWINGUP_SETTINGS)
        ),
    ]
    batch = perturbed_hanging(n, np.random.default_rng(0))
    config = sc.load("cartpole-swingup")
    result = sc.run(config, n=n, batch=batch)
    metrics = [sc.scenario_metrics(config, result, i) for i in range(n)]
    row = summary(
        f"ours, {n} perturbed starts (batched engine)",
        [m["swingup_time_s"] for m in metrics],
        sum(m["success"] for m in metrics),
        n,
        max(m["max_abs_cart_position_m"] for m in metrics),
    )
    rows.append(row)
    for label, model in FOREIGN.items():
        geo = read_cartpole(model, **NAMES)
        times, ok = [], 0
        for seed in range(n):
            policy = make_policy(model, "swingup", control_period=0.01, **NAMES)
            qpos, qvel = hanging_state(model, geo, np.random.default_rng(seed))
            out = run_policy(model, policy, duration=10.0, qpos0=qpos, qvel0=qvel)
            up, success = swingup_outcome(out, geo.track_limit)
            times.append(up)
            ok += success
        case = f"{label}, {n} perturbed starts (`make_policy`: plan, LQR from the model)"
        rows.append(summary(case, times, ok, n))
    if args.json:
        table = {"columns": COLUMNS, "rows": rows}
        atomic_write_json(args.json, {"command": COMMAND, "tables": {"swingup": table}})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
