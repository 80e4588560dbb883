"""The dm_env environments follow dm_env's conventions and score our controller."""

import dm_env
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from smcsim.adapters import envs
from smcsim.adapters.policy import make_policy
from smcsim.sim.metrics import compute_metrics, swingup_metrics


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


# every override that sets the plant or the loop reaches the environment: one check each
def _model_check(key, value, read):
    return key, value, read


def _dof(model, joint: str, field: str) -> float:
    return float(getattr(model, field)[model.joint(joint).dofadr[0]])


PHYSICS_OVERRIDES = [
    ("true_cart_mass", 1.3, lambda m: m.body("cart").mass[0]),
    ("true_pole_mass", 0.2, lambda m: m.body("pole").mass[0]),
    ("true_pole_inertia", 0.009, lambda m: m.body("pole").inertia[0]),
    ("true_pole_com", 0.35, lambda m: m.body("pole").ipos[2]),
    ("cart_mass", 1.4, lambda m: m.body("cart").mass[0]),  # the truth is the model's
    ("true_slider_damping", 0.3, lambda m: _dof(m, "slider", "dof_damping")),
    ("true_hinge_damping", 0.02, lambda m: _dof(m, "hinge", "dof_damping")),
    ("true_slider_friction", 0.7, lambda m: _dof(m, "slider", "dof_frictionloss")),
    ("true_hinge_friction", 0.01, lambda m: _dof(m, "hinge", "dof_frictionloss")),
    ("true_motor_gain", 0.8, lambda m: m.actuator_gainprm[0, 0] / _own_gain()),
    ("true_force_limit", 7.0, lambda m: m.actuator_ctrlrange[0, 1]),
    ("true_track_limit", 1.2, lambda m: m.jnt_range[m.joint("slider").id, 1]),
]


def _own_gain() -> float:
    return float(envs.load("cartpole-swingup").physics.model.actuator_gainprm[0, 0])


@pytest.mark.parametrize(("key", "value", "read"), PHYSICS_OVERRIDES, ids=lambda p: str(p))
def test_each_plant_override_reaches_the_physics(key, value, read):
    env = envs.load("cartpole-swingup", overrides={key: value})
    assert read(env.physics.model) == pytest.approx(value, rel=1e-9)
    assert read(envs.load("cartpole-swingup").physics.model) != pytest.approx(value)


def _push(env, action: float, steps: int):
    env.reset()
    out = []
    for _ in range(steps):
        step = env.step(np.array([action]))
        out.append((env.physics.data.actuator_force[0], env.physics.data.qvel.copy(), step))
    return out


def test_the_true_motor_gain_and_force_limit_act_when_stepped():
    weak = _push(
        envs.load("cartpole-swingup", init_noise=0.0, overrides={"true_motor_gain": 0.5}), 8.0, 1
    )
    own = _push(envs.load("cartpole-swingup", init_noise=0.0), 8.0, 1)
    assert weak[0][0] == pytest.approx(0.5 * own[0][0])
    capped = envs.load("cartpole-swingup", init_noise=0.0, overrides={"true_force_limit": 5.0})
    assert capped.action_spec().maximum[0] == 10.0  # the limit the agent is told
    assert _push(capped, 8.0, 1)[0][0] == pytest.approx(5.0)


def test_slider_friction_holds_a_push_below_it():
    env = envs.load("cartpole-swingup", init_noise=0.0, overrides={"true_slider_friction": 5.0})
    held = max(abs(qvel[0]) for _, qvel, _ in _push(env, 3.0, 20))
    free = abs(_push(envs.load("cartpole-swingup", init_noise=0.0), 3.0, 20)[-1][1][0])
    # MuJoCo's dry friction is a soft constraint: the held cart creeps, 30x slower here
    assert held < 0.01 and free > 0.25, (held, free)


def test_the_true_track_ends_the_episode_where_the_slider_stops():
    env = envs.load("cartpole-swingup", init_noise=0.0, overrides={"true_track_limit": 0.4})
    env.reset()
    periods, step = 0, None
    while periods < 300 and (step is None or not step.last()):
        step = env.step(np.array([10.0]))
        periods += 1
    assert step.discount == 0.0 and periods < 100  # well before the 1.5 m track would end it
    assert abs(env.physics.named.data.qpos["slider"][0]) == pytest.approx(0.4, abs=0.02)


@pytest.mark.parametrize(("periods", "physics_steps"), [(1, 0), (2, 3), (0, 4)])
def test_delay_holds_each_action_back(periods, physics_steps):
    env = envs.load(
        "cartpole-swingup",
        init_noise=0.0,
        overrides={"delay_periods": periods, "delay_steps": physics_steps},
    )
    delay = periods * 10 + physics_steps  # 10 physics steps per 10 ms period
    assert env.physics.delay == delay
    env.reset()
    ctrl = []
    for _ in range(4):  # record the motor's command after each physics step
        env.task.before_step(np.array([6.0]), env.physics)
        for _ in range(10):
            env.physics.step(1)
            ctrl.append(env.physics.data.ctrl[0])
    expected = [6.0 if j >= delay else 0.0 for j in range(40)]
    assert ctrl == expected


def test_sensor_noise_enters_the_observation_not_the_physics():
    std = {"noise_x": 0.01, "noise_theta": 0.02, "noise_x_dot": 0.03, "noise_theta_dot": 0.04}
    env = envs.load("cartpole-swingup", seed=3, init_noise=0.0, overrides=std)
    env.reset()
    errors = []
    for _ in range(400):
        step = env.step(np.zeros(1))
        q, v = env.physics.data.qpos, env.physics.data.qvel
        obs = step.observation
        theta = np.arctan2(obs["position"][2], obs["position"][1])
        errors.append(
            [
                obs["position"][0] - q[0],
                np.angle(np.exp(1j * (theta - q[1]))),
                *(obs["velocity"] - v),
            ]
        )
    measured = np.std(np.array(errors), axis=0)
    np.testing.assert_allclose(measured, list(std.values()), rtol=0.15)
    quiet = envs.load("cartpole-swingup", seed=3, init_noise=0.0)
    quiet.reset()
    for _ in range(400):
        quiet.step(np.zeros(1))
    np.testing.assert_array_equal(quiet.physics.data.qpos, env.physics.data.qpos)


@pytest.mark.parametrize("key", ["kp", "pid_kd", "reaching_law", "balance_law", "swing_cart_kx"])
def test_a_controllers_parameter_is_refused(key):
    value = {"reaching_law": "power", "balance_law": "pid"}.get(key, 1.0)
    with pytest.raises(ValueError, match=rf"{key}: a controller's parameters"):
        envs.load("cartpole-swingup", overrides={key: value})


def test_the_twin_is_refused_in_an_environment():
    with pytest.raises(ValueError, match="plant=twin: an environment steps the MuJoCo model"):
        envs.load("cartpole-swingup", overrides={"plant": "twin"})


def test_every_parameter_is_handled_or_refused():
    """The docstring's accounting covers every scenario parameter: a new one must be
    placed in it (and reach the environment) or be refused."""
    config = envs.sc.load("cartpole-swingup")
    handled = {
        "duration",
        "control_period",
        "physics_step",
        "transient",
        "chatter_hz",
        "integrator",
        "plant",
        "theta0",
        "theta_dot0",
        "x0",
        "x_dot0",
        "force_limit",
        "track_limit",
        "dist",
        "dist_amp",
        "dist_channel",
        "dist_omega",
        "dist_time",
        "dist_width",
        "noise_std",
        "seed",
        "run_index",
        "success_tol",
        "success_window",
        "delay_periods",
        "delay_steps",
        *envs.SENSOR_NOISE_KEYS,
        "cart_mass",
        "pole_mass",
        "pole_inertia",
        "pole_com",
        *(k for k, _, _ in PHYSICS_OVERRIDES),
    }
    refused = set(envs.controller_keys(config))
    assert not handled & refused
    assert handled | refused == set(config.scenario.schema())
