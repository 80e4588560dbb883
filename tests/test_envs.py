"""The dm_env environments follow dm_env's conventions and score our controller."""

import dm_env
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from smcsim import envs
from smcsim.metrics import compute_metrics, swingup_metrics
from smcsim.policy import make_policy


class SwingUpConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return envs.load("cartpole-swingup", seed=0, overrides={"duration": 0.5})


class BalanceConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return envs.load("cartpole-balance", seed=0, overrides={"duration": 0.5})


@pytest.mark.parametrize("name", envs.ENVIRONMENTS)
def test_first_step_has_no_reward_and_specs_validate(name):
    env = envs.load(name, seed=1, overrides={"duration": 0.2})
    first = env.reset()
    assert first.step_type == dm_env.StepType.FIRST
    assert first.reward is None and first.discount is None
    for key, spec in env.observation_spec().items():
        spec.validate(first.observation[key])
    action = np.zeros(env.action_spec().shape)
    env.action_spec().validate(action)
    step = env.step(action)
    assert step.step_type == dm_env.StepType.MID and 0.0 <= step.reward <= 1.0


def test_seeded_resets_repeat():
    a = envs.load("cartpole-swingup", seed=5)
    b = envs.load("cartpole-swingup", seed=5)
    c = envs.load("cartpole-swingup", seed=6)
    first_a, first_b = a.reset().observation, b.reset().observation
    for key in first_a:
        np.testing.assert_array_equal(first_a[key], first_b[key])
    assert not np.array_equal(first_a["position"], c.reset().observation["position"])
    # the same environment reseeded by construction repeats its episode sequence
    second_a, second_b = a.reset().observation, b.reset().observation
    np.testing.assert_array_equal(second_a["velocity"], second_b["velocity"])


def test_action_spec_is_the_force_limit_and_hanging_start():
    env = envs.load("cartpole-swingup", seed=0, init_noise=0.0)
    spec = env.action_spec()
    np.testing.assert_allclose(spec.minimum, [-10.0])
    np.testing.assert_allclose(spec.maximum, [10.0])
    obs = env.reset().observation
    np.testing.assert_allclose(obs["position"], [0.0, -1.0, 0.0], atol=1e-12)


def test_our_swingup_controller_solves_the_environment():
    env = envs.load("cartpole-swingup", seed=2)
    policy = make_policy(env.physics.model.ptr, "swingup", control_period=0.01)

    def act(_step):
        data = env.physics.data
        return policy(data.time, data.qpos, data.qvel)

    result = envs.rollout(env, act)
    m = swingup_metrics(result, force_limit=10.0, track_limit=1.5)
    assert m["success"] and m["swingup_time_s"] < 3.0
    assert compute_metrics(result)["max_abs_u"] <= 10.0


def test_doing_nothing_fails_the_same_criteria():
    env = envs.load("cartpole-swingup", seed=2)
    result = envs.rollout(env, lambda _step: np.zeros(1))
    assert not swingup_metrics(result, force_limit=10.0, track_limit=1.5)["success"]


def test_unknown_environment():
    with pytest.raises(ValueError, match="unknown environment 'cartpole-run'"):
        envs.load("cartpole-run")


def test_mismatched_plant_parameters_reach_the_physics():
    env = envs.load("cartpole-balance", overrides={"true_pole_mass": 0.2, "true_pole_com": 0.35})
    model = env.physics.model
    assert model.body("pole").mass[0] == pytest.approx(0.2)
    np.testing.assert_allclose(model.body("pole").ipos, [0, 0, 0.35])
    assert envs.load("cartpole-balance").physics.model.body("pole").mass[0] == pytest.approx(0.1)
