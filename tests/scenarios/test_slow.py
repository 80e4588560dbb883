"""Longer robustness runs, excluded by default: ``pytest -m slow``."""

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.adapters.policy import make_policy, run_policy
from smcsim.models.foreign import (
    NAMES,
    foreign_cartpole,
    hanging_state,
    perturbed_hanging,
    swingup_outcome,
)
from smcsim.plants.mjcf import read_cartpole
from smcsim.sim.metrics import swingup_metrics

pytestmark = pytest.mark.slow


def test_swingup_succeeds_from_20_perturbed_starts():
    n = 20
    batch = perturbed_hanging(n, np.random.default_rng(11))
    result = sc.run(sc.load("cartpole-swingup"), n=n, batch=batch)
    for i in range(n):
        m = swingup_metrics(result, i, force_limit=10.0, track_limit=1.5)
        assert m["success"] and m["swingup_time_s"] <= 3.0, (i, m)


@pytest.mark.parametrize("seed", range(5))
def test_long_pole_swingup_over_seeds(seed):
    model = foreign_cartpole()
    geo = read_cartpole(model, **NAMES)
    policy = make_policy(model, "swingup", control_period=0.01, **NAMES)
    qpos, qvel = hanging_state(model, geo, np.random.default_rng(100 + seed))
    out = run_policy(model, policy, duration=10.0, qpos0=qpos, qvel0=qvel)
    up, ok = swingup_outcome(out, geo.track_limit)
    assert ok and up is not None and up < 6.0


def test_full_length_batches_equal_single_runs():
    config = sc.load("cartpole-balance")
    thetas = np.linspace(-0.25, 0.25, 8)
    batch = sc.run(config, n=8, batch={"theta0": thetas})
    for i in (0, 3, 7):
        single = sc.run(config, n=1, batch={"theta0": thetas[i : i + 1]})
        np.testing.assert_array_equal(batch.state[i], single.state[0])
