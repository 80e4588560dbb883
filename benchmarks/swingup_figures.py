"""Swing-up figures: our model over perturbed hanging starts, and foreign MuJoCo cart-poles.

Usage: python benchmarks/swingup_figures.py [--seeds 20]
Each start perturbs theta = pi, x, and both rates by N(0, 0.05 rad), N(0, 0.05 m),
N(0, 0.1 rad/s), N(0, 0.05 m/s). Prints success count and swing-up time min/median/max.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from smcsim import scenarios as sc
from smcsim.metrics import swingup_metrics
from smcsim.policy import make_policy, read_cartpole, run_policy
from smcsim.swingup import wrap_angle

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from cartpoles import foreign_cartpole, hanging_state

FOREIGN = {
    "1 m pole, geared ctrl +-1 x 10, +-1.8 m, 10 ms RK4": foreign_cartpole(),
    "hinge reversed, 0.6 m, 2 ms Euler": foreign_cartpole(
        hinge_axis=(0.0, -1.0, 0.0),
        pole_length=0.6,
        gear=1.0,
        ctrl_limit=10.0,
        track=1.5,
        timestep=0.002,
        integrator="Euler",
    ),
    "hanging at qpos 0, damped, 2 ms implicitfast": foreign_cartpole(
        hanging_at_zero=True, damping=(0.1, 0.002), timestep=0.002, integrator="implicitfast"
    ),
}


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
    rng = np.random.default_rng(0)
    batch = {
        "theta0": np.pi + rng.normal(0, 0.05, n),
        "x0": rng.normal(0, 0.05, n),
        "theta_dot0": rng.normal(0, 0.1, n),
        "x_dot0": rng.normal(0, 0.05, n),
    }
    result = sc.run(sc.load("cartpole-swingup"), n=n, batch=batch)
    metrics = [swingup_metrics(result, i, force_limit=10.0, track_limit=1.5) for i in range(n)]
    summary(
        "ours (cartpole-swingup, batched engine)",
        [m["swingup_time_s"] for m in metrics],
        sum(m["success"] for m in metrics),
        n,
    )
    for label, model in FOREIGN.items():
        names = {"slider": "rail_joint", "hinge": "pivot"}
        geo = read_cartpole(model, **names)
        times, ok = [], 0
        for seed in range(n):
            policy = make_policy(model, "swingup", control_period=0.01, **names)
            qpos, qvel = hanging_state(model, geo, np.random.default_rng(seed))
            out = run_policy(model, policy, duration=10.0, qpos0=qpos, qvel0=qvel)
            theta = np.abs(wrap_angle(out["state"][:, 1]))
            x = np.abs(out["state"][:, 0])
            last = out["time"] >= out["time"][-1] - 2.0
            above = np.flatnonzero(theta >= 0.1)
            up = (
                None
                if above.size == 0 or above[-1] + 1 >= theta.size
                else out["time"][above[-1] + 1]
            )
            times.append(up)
            ok += bool(
                theta[last].max() < 0.05
                and x[last].max() < 0.1
                and x.max() < geo.track_limit - 1e-3
            )
        summary(label, times, ok, n)


if __name__ == "__main__":
    main()
