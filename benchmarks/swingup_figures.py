"""Swing-up figures: our model over perturbed hanging starts, and foreign MuJoCo cart-poles.

Usage: python benchmarks/swingup_figures.py [--seeds 20]
Each start perturbs theta = pi, x, and both rates by N(0, 0.05 rad), N(0, 0.05 m),
N(0, 0.1 rad/s), N(0, 0.05 m/s). Prints success count and swing-up time min/median/max.
"""

from __future__ import annotations

import argparse

import numpy as np

from smcsim import scenarios as sc
from smcsim.metrics import swingup_metrics
from smcsim.models.foreign import (
    NAMES,
    foreign_models,
    hanging_state,
    perturbed_hanging,
    swingup_outcome,
)
from smcsim.plants.mjcf import read_cartpole
from smcsim.policy import make_policy, run_policy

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


def summary(label: str, times: list[float | None], successes: int, n: int) -> None:
    done = np.array([t for t in times if t is not None])
    span = (
        f"{done.min():.2f} / {np.median(done):.2f} / {done.max():.2f} s" if done.size else "never"
    )
    print(f"{label:52s} success {successes}/{n}   swing-up min/median/max {span}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    n = args.seeds
    batch = perturbed_hanging(n, np.random.default_rng(0))
    result = sc.run(sc.load("cartpole-swingup"), n=n, batch=batch)
    metrics = [swingup_metrics(result, i, force_limit=10.0, track_limit=1.5) for i in range(n)]
    summary(
        "ours (cartpole-swingup, batched engine)",
        [m["swingup_time_s"] for m in metrics],
        sum(m["success"] for m in metrics),
        n,
    )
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
        summary(label, times, ok, n)


if __name__ == "__main__":
    main()
