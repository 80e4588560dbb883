"""The Gymnasium environments: Gymnasium's own checker, the reward and success against the
scenario's metrics for the same trajectory, domain randomisation, the vector environment
against single environments, rendering."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from smcsim import scenarios as sc
from smcsim.adapters import gym as sgym
from smcsim.adapters.external import PolicyController
from smcsim.adapters.interface import Interface, env_config
from smcsim.sim.engine import simulate
from smcsim.sim.metrics import UP_ANGLE_RAD

SHORT = {"cartpole": {"duration": 2.0}, "tank": {"duration": 30.0}, "vdp": {"duration": 2.0}}
VARY = {
    "cartpole": "cartpole",
    "tank": "true_discharge=*0.8:1.2 true_radius=*0.9:1.1",
    "vdp": "true_damping=*0.5:1.5 x10=-0.2:0.2",
}


def _family(env_id: str) -> str:
    return sc.SCENARIOS[sgym.ENV_IDS[env_id]].plant


@pytest.mark.parametrize("with_vary", [False, True])
@pytest.mark.parametrize("env_id", list(sgym.ENV_IDS))
def test_gymnasium_checker_passes_on_every_registered_environment(env_id, with_vary):
    family = _family(env_id)
    kwargs = {"overrides": SHORT[family]}
    if with_vary:
        kwargs["vary"] = VARY[family]
    env = gymnasium.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its notes on unbounded velocities
        check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    specs = sgym.ENVELOPES["cartpole"][0] if family == "cartpole" else VARY[family].split()
    assert set(info["draw"]) == ({s.split("=")[0] for s in specs} if with_vary else set())
    env.close()


def _replay(scenario: str, overrides: dict):
    """A recorded action sequence (the scenario's own controller's commands, as actions)
    run by the engine, as ``smcsim run`` runs a controller, and through the environment:
    (engine result, its metrics, the environment's rewards, last info, states)."""
    config = env_config(scenario, overrides)
    setup = sc.build(config, config.scenario.default_controller)
    interface = Interface.of(config, setup.spec)
    recorded = simulate(setup.spec, setup.controller, compiled=False)
    actions = interface.action_of(np.clip(recorded.control[0], *interface.limits))
    step = iter(actions)
    replay = PolicyController(
        "replay", lambda obs: np.array([[next(step)]]), interface, config["control_period"]
    )
    result = simulate(setup.spec, replay)
    metrics = sc.scenario_metrics(config, result)
    env = sgym.SmcsimEnv(scenario, overrides=overrides)
    env.reset(seed=0)
    rewards, states = [], []
    for action in actions:
        states.append(env._runs.episodes.x[0].copy())
        _, reward, terminated, truncated, info = env.step(np.array([action]))
        rewards.append(reward)
        if terminated or truncated:
            break
    return result, metrics, np.array(rewards), info, np.array(states)


@pytest.mark.parametrize(
    ("scenario", "overrides"),
    [
        ("cartpole-swingup", {}),
        ("cartpole-swingup", {"plant": "twin", "true_pole_mass": 0.13, "delay_periods": 1}),
        ("cartpole-balance", {"duration": 4.0}),
        ("cartpole-balance-rig", {}),
        ("tank-leak", {"duration": 200.0}),
        ("vdp-track", {"duration": 6.0}),
    ],
)
def test_reward_and_success_follow_the_scenarios_metrics_for_the_same_actions(scenario, overrides):
    result, metrics, rewards, info, states = _replay(scenario, overrides)
    n = int(result.valid_samples[0])
    assert len(rewards) == n
    np.testing.assert_array_equal(states, result.state[0, :n])  # the same run, to the bit
    assert metrics["success"] is not None
    assert info["success"] == metrics["success"]
    assert info["metrics"]["success"] == metrics["success"]
    if sc.SCENARIOS[scenario].swingup_criteria:
        theta = np.angle(np.exp(1j * result.state[0, :n, 1]))
        down = np.sum(np.abs(theta) > UP_ANGLE_RAD) * result.control_period
        assert -rewards.sum() == pytest.approx(down, abs=1e-9)
        if metrics["success"]:
            # the return tells the swing-up time: the pole is down until it is up
            assert -rewards.sum() == pytest.approx(metrics["swingup_time_s"], abs=0.05)
    else:
        assert -rewards.sum() == pytest.approx(metrics["ise"], rel=1e-9)


def test_a_run_that_leaves_the_track_is_terminated_and_charged_for_the_time_left():
    env = sgym.make("smcsim/CartPoleSwingUp-v0")
    env.reset(seed=0)
    total, steps = 0.0, 0
    while True:
        _, reward, terminated, truncated, info = env.step(np.array([1.0], np.float32))
        total += reward
        steps += 1
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["status"] == "left_track" and info["success"] is False
    # down all along, and charged for the periods it did not run: minus the duration
    assert total == pytest.approx(-10.0, abs=1e-9)
    assert steps < 300
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0]))


def test_domain_randomisation_draws_from_the_envelope_seeded_by_reset():
    env = sgym.make("smcsim/CartPoleSwingUp-v0", vary="true_pole_mass=*0.7:1.3 delay_periods=0:1")
    nominal = sc.load("cartpole-swingup")["pole_mass"]
    draws = [env.reset(seed=s)[1]["draw"] for s in range(12)]
    masses = [d["true_pole_mass"] for d in draws]
    assert all(0.7 * nominal <= m <= 1.3 * nominal for m in masses)
    assert {d["delay_periods"] for d in draws} == {0, 1}
    assert env.reset(seed=4)[1]["draw"] == draws[4]  # a seed repeats its plant
    # the drawn plant is the one stepped: a heavier pole falls differently
    runs = env.unwrapped._runs
    assert runs.episodes.values["true_pole_mass"][0] == draws[4]["true_pole_mass"]


def test_a_named_envelope_brings_its_sensor_noise():
    env = sgym.SmcsimEnv("cartpole-balance", vary="cartpole")
    assert env.config["noise_theta"] == pytest.approx(1e-3)
    obs = np.array([env.reset(seed=s)[0] for s in range(20)])
    assert np.std(obs[:, 1]) > 2e-4  # the measured angle carries noise
    assert np.allclose(env.unwrapped._runs.episodes.x[:, 1], 0.2)


def _episodes(env_id, kwargs, n, steps, seed):
    """The vector environment beside ``n`` single ones with the same seeds and actions,
    with Gymnasium's next-step autoreset; how many episodes ended."""
    vec = sgym.make_vec(env_id, n, **kwargs)
    singles = [sgym.make(env_id, **kwargs) for _ in range(n)]
    vobs, _ = vec.reset(seed=seed)
    sobs = np.array([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(vobs, sobs)
    rng = np.random.default_rng(seed)
    pending = np.zeros(n, dtype=bool)
    ends = 0
    for _ in range(steps):
        actions = np.clip(rng.normal(0.4, 0.6, (n, 1)), -1, 1).astype(np.float32)
        vobs, vrew, vterm, vtrunc, _ = vec.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:
                obs, _ = env.reset()
                reward, terminated, truncated = 0.0, False, False
            else:
                obs, reward, terminated, truncated, _ = env.step(actions[i])
            np.testing.assert_array_equal(obs, vobs[i])
            assert reward == vrew[i]
            assert (terminated, truncated) == (vterm[i], vtrunc[i])
            pending[i] = terminated or truncated
            ends += pending[i]
    return ends


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("smcsim/CartPoleSwingUp-v0", {"vary": "cartpole-wide", "overrides": {"duration": 1.5}}),
        (
            "smcsim/CartPoleSwingUp-v0",
            {"vary": "true_cart_mass=*0.5:1.5 delay_periods=0:2", "overrides": {"plant": "twin"}},
        ),
        ("smcsim/VanDerPol-v0", {"vary": VARY["vdp"], "overrides": {"duration": 0.5}}),
    ],
)
def test_the_vector_environment_runs_the_single_environments_runs(env_id, kwargs):
    ends = _episodes(env_id, kwargs, n=5, steps=320, seed=11)
    assert ends >= 8  # episodes ended and restarted at different times


def test_make_vec_gives_the_batched_vector_environment():
    vec = gymnasium.make_vec(
        "smcsim/CartPoleBalance-v0", num_envs=3, vectorization_mode="vector_entry_point"
    )
    assert isinstance(vec.unwrapped, sgym.SmcsimVectorEnv)
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (3, 4) and vec.action_space.shape == (3, 1)


def test_the_rerun_render_mode_writes_each_episode(tmp_path):
    path = tmp_path / "episodes.rrd"
    env = sgym.SmcsimEnv(
        "vdp-track", overrides={"duration": 0.3}, render_mode="rerun", rrd=str(path)
    )
    for seed in (0, 1):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(np.array([0.1]))
            done = terminated or truncated
    assert not path.exists()  # written atomically when the environment closes
    env.close()
    assert path.stat().st_size > 1000


RENDER = """
import sys
import numpy as np
from smcsim.adapters import gym as sgym
env = sgym.SmcsimEnv("cartpole-swingup", render_mode="rgb_array", width=64, height=48)
env.reset(seed=0)
try:
    frame = env.render()
except RuntimeError as err:
    print("no-gl", err)
    sys.exit(0)
for _ in range(30):
    env.step(np.array([1.0]))
later = env.render()
print(frame.shape, frame.dtype, bool((frame != later).any()))
"""


def test_rgb_array_renders_the_mujoco_model_or_says_what_it_needs():
    # MuJoCo picks its OpenGL back end at import: a process of its own, with EGL
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run(
        [sys.executable, "-c", RENDER], capture_output=True, text=True, timeout=300, env=env
    )
    assert proc.returncode == 0, proc.stderr
    if proc.stdout.startswith("no-gl"):
        assert "OpenGL" in proc.stdout
        pytest.skip(f"no OpenGL context here: {proc.stdout.strip()}")
    assert proc.stdout.split() == ["(48,", "64,", "3)", "uint8", "True"]
    with pytest.raises(ValueError, match="render mode"):
        sgym.SmcsimEnv("cartpole-swingup", overrides={"plant": "twin"}, render_mode="rgb_array")
