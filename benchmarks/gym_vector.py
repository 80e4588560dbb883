"""The vector environment (``SmcsimVectorEnv``: all runs in one engine call per control
period) against Gymnasium's ``SyncVectorEnv`` of the same single environments, stepping
the same random actions with next-step autoreset, at ``N = 1, 16, 256`` runs.

Per scenario and ``N``: environment steps per second of each (``N`` runs x periods / wall
time, after a warm-up that compiles and builds everything) and the ratio, measured in this
run. The plants are drawn from an envelope (``vary``) so that every run steps its own
plant and episodes end and restart at different times.

Usage: ``python benchmarks/gym_vector.py [--steps 200] [--json PATH]`` (about 3 minutes
on 2 cores)
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

from smcsim.adapters import gym as sgym
from smcsim.io import atomic_write_json

COMMAND = "python benchmarks/gym_vector.py --json docs/results/gym_vector.json"
CASES = (
    ("smcsim/CartPoleSwingUp-v0", "MuJoCo", {"vary": "cartpole", "overrides": {"duration": 2.0}}),
    (
        "smcsim/CartPoleSwingUp-v0",
        "twin",
        {"vary": "cartpole", "overrides": {"plant": "twin", "duration": 2.0}},
    ),
    (
        "smcsim/VanDerPol-v0",
        "analytic",
        {"vary": "true_damping=*0.5:1.5", "overrides": {"duration": 2.0}},
    ),
)
SIZES = (1, 16, 256)
COLUMNS = [
    "environment",
    "plant",
    "N",
    "SyncVectorEnv (steps/s)",
    "SmcsimVectorEnv (steps/s)",
    "speed-up",
]


def rate(env, n: int, steps: int, seed: int) -> float:
    """Environment steps per second of ``env`` over ``steps`` calls of random actions."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    actions = rng.uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    for a in actions[:10]:  # warm-up: compile, first calls
        env.step(a)
    start = time.perf_counter()
    for a in actions:
        env.step(a)
    return n * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=200, help="timed steps per case")
    parser.add_argument("--json", metavar="PATH", help="write the table for the docs")
    args = parser.parse_args()
    rows, values = [], {}
    for env_id, plant, kwargs in CASES:
        for n in SIZES:
            sync = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="sync", **kwargs)
            batched = sgym.make_vec(env_id, n, **kwargs)
            ours = rate(batched, n, args.steps, 0)
            theirs = rate(sync, n, args.steps, 0)
            sync.close()
            batched.close()
            ratio = ours / theirs
            rows.append([env_id, plant, n, f"{theirs:,.0f}", f"{ours:,.0f}", f"{ratio:.1f}x"])
            print(
                f"{env_id} ({plant}) N={n}: SyncVectorEnv {theirs:,.0f} steps/s, "
                f"SmcsimVectorEnv {ours:,.0f} steps/s, {ratio:.1f}x",
                flush=True,
            )
            values[f"{plant}_{n}"] = f"{ratio:.1f}x"
    if args.json:
        tables = {"speed": {"columns": COLUMNS, "rows": rows}}
        atomic_write_json(args.json, {"command": COMMAND, "tables": tables, "values": values})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
