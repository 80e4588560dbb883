"""Every public function of ``smcsim``, ``smcsim.adapters.*`` and ``smcsim.tuning`` refuses a
wrong type, a wrong shape, NaN and an out-of-range value with a ``TypeError`` or
``ValueError`` whose message names the argument, before any work.

The table below holds the bad calls of each function; the walk over the packages' public
names fails for a public callable the table does not cover, so a new function comes with
its bad-input cases.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import smcsim
from smcsim import scenarios as sc
from smcsim import tuning
from smcsim.adapters import envs, policy
from smcsim.adapters import gym as sgym
from smcsim.plants.mjcf import build_model

NAN = math.nan


@pytest.fixture(scope="module")
def ctx():
    config = sc.load("vdp-track", {"duration": 1})
    setup = sc.build(config, "pid-smc")
    model = build_model(track_limit=1.5, force_limit=10.0)
    env = envs.load("cartpole-balance", seed=0)
    env.reset()
    return {
        "config": config,
        "result": sc.run(config),
        "setup": setup,
        "model": model,
        "policy": policy.make_policy(model, control_period=0.01),
        "env": env,
        "space": tuning.Space.make(["kp"]),
    }


def _ctrl_gains(c) -> dict:
    return {k: c["config"][k] for k in ("kp", "ki", "kd", "k", "ksc", "alpha", "phi")}


def _ctrl(c, **kw):
    """``build_controller`` of PID-SMC with the scenario's gains, ``kw`` replacing any."""
    args = {
        "model": c["setup"].spec.nominal,
        "gains": _ctrl_gains(c),
        "control_period": 0.01,
        "input_sign": 1.0,
    }
    return smcsim.build_controller("pid-smc", **{**args, **kw})


def _gym_env():
    env = sgym.SmcsimEnv("vdp-track", overrides={"duration": 1.0})
    env.reset(seed=0)
    return env


def _gym_vec():
    env = sgym.SmcsimVectorEnv(2, "vdp-track", overrides={"duration": 1.0})
    env.reset(seed=0)
    return env


def _quadratic(z):
    return np.sum(z**2, axis=1)


# function name -> (description, call on the fixture's context, the argument's name)
CASES: dict[str, list[tuple[str, object, str]]] = {
    "smcsim.load": [
        ("name not a string", lambda c: smcsim.load(3), "name"),
        ("overrides a list", lambda c: smcsim.load("vdp-track", [("kp", 1)]), "overrides"),
        ("a NaN gain", lambda c: smcsim.load("vdp-track", {"kp": NAN}), "kp"),
        ("out of range", lambda c: smcsim.load("vdp-track", {"duration": -1}), "duration"),
    ],
    "smcsim.build": [
        ("config a name", lambda c: smcsim.build("vdp-track", "pid-smc"), "config"),
        ("controller not a string", lambda c: smcsim.build(c["config"], 3), "controller"),
        ("n of 0", lambda c: smcsim.build(c["config"], "pid-smc", n=0), "n"),
        ("n a float", lambda c: smcsim.build(c["config"], "pid-smc", n=1.5), "n"),
        ("batch a list", lambda c: smcsim.build(c["config"], "pid-smc", batch=[1]), "batch"),
    ],
    "smcsim.run": [
        ("config a name", lambda c: smcsim.run("vdp-track"), "config"),
        ("n negative", lambda c: smcsim.run(c["config"], n=-1), "n"),
        ("progress not callable", lambda c: smcsim.run(c["config"], progress=3), "progress"),
    ],
    "smcsim.scenario_metrics": [
        ("config a name", lambda c: smcsim.scenario_metrics("x", c["result"]), "config"),
        ("result a string", lambda c: smcsim.scenario_metrics(c["config"], "r"), "result"),
        ("i past the batch", lambda c: smcsim.scenario_metrics(c["config"], c["result"], 5), "i"),
        ("i a string", lambda c: smcsim.scenario_metrics(c["config"], c["result"], "0"), "i"),
    ],
    "smcsim.compute_metrics": [
        ("result a dict", lambda c: smcsim.compute_metrics({}), "result"),
        ("i past the batch", lambda c: smcsim.compute_metrics(c["result"], 5), "i"),
        (
            "transient NaN",
            lambda c: smcsim.compute_metrics(c["result"], transient_s=NAN),
            "transient_s",
        ),
        (
            "transient < 0",
            lambda c: smcsim.compute_metrics(c["result"], transient_s=-1),
            "transient_s",
        ),
        ("chatter_hz 0", lambda c: smcsim.compute_metrics(c["result"], chatter_hz=0), "chatter_hz"),
    ],
    "smcsim.simulate": [
        ("spec a string", lambda c: smcsim.simulate("s", c["setup"].controller), "spec"),
        ("controller a string", lambda c: smcsim.simulate(c["setup"].spec, "pid"), "controller"),
        (
            "compiled a string",
            lambda c: smcsim.simulate(c["setup"].spec, c["setup"].controller, compiled="yes"),
            "compiled",
        ),
    ],
    "smcsim.build_controller": [
        ("gains a list", lambda c: _ctrl(c, gains=[1]), "gains"),
        ("a NaN gain", lambda c: _ctrl(c, gains={**_ctrl_gains(c), "kp": NAN}), "kp"),
        ("a negative gain", lambda c: _ctrl(c, gains={**_ctrl_gains(c), "kd": -1.0}), "kd"),
        ("period a string", lambda c: _ctrl(c, control_period="fast"), "control_period"),
        ("period NaN", lambda c: _ctrl(c, control_period=NAN), "control_period"),
        ("period 0", lambda c: _ctrl(c, control_period=0.0), "control_period"),
        ("input_sign 0", lambda c: _ctrl(c, input_sign=0.0), "input_sign"),
        ("model a string", lambda c: _ctrl(c, model="m"), "model"),
        ("limits reversed", lambda c: _ctrl(c, windup_limits=(1, -1)), "windup_limits"),
        ("limits a number", lambda c: _ctrl(c, windup_limits=3), "windup_limits"),
    ],
    "smcsim.make_policy": [
        ("model a string", lambda c: smcsim.make_policy("m"), "model"),
        (
            "period a string",
            lambda c: smcsim.make_policy(c["model"], control_period="fast"),
            "control_period",
        ),
        (
            "period NaN",
            lambda c: smcsim.make_policy(c["model"], control_period=NAN),
            "control_period",
        ),
        (
            "period < 0",
            lambda c: smcsim.make_policy(c["model"], control_period=-1),
            "control_period",
        ),
        ("controller unknown", lambda c: smcsim.make_policy(c["model"], "bang"), "controller"),
        ("gains a list", lambda c: smcsim.make_policy(c["model"], gains=[1]), "gains"),
        ("a NaN gain", lambda c: smcsim.make_policy(c["model"], gains={"kp": NAN}), "kp"),
        (
            "swingup_gains a dict",
            lambda c: smcsim.make_policy(c["model"], swingup_gains={}),
            "swingup_gains",
        ),
        (
            "anti_windup a string",
            lambda c: smcsim.make_policy(c["model"], anti_windup="no"),
            "anti_windup",
        ),
        ("slider not a string", lambda c: smcsim.make_policy(c["model"], slider=3), "slider"),
        (
            "balance_law unknown",
            lambda c: smcsim.make_policy(c["model"], balance_law="x"),
            "balance_law",
        ),
        (
            "delay < 0",
            lambda c: smcsim.make_policy(c["model"], control_period=0.01, delay_periods=-1),
            "delay_periods",
        ),
        (
            "balance_design unknown",
            lambda c: smcsim.make_policy(c["model"], balance_law="lqr", balance_design="x"),
            "balance_design",
        ),
        (
            "balance_design not a string",
            lambda c: smcsim.make_policy(c["model"], balance_design=1),
            "balance_design",
        ),
    ],
    "smcsim.run_policy": [
        ("model a string", lambda c: smcsim.run_policy("m", c["policy"], duration=0.1), "model"),
        ("policy a string", lambda c: smcsim.run_policy(c["model"], "p", duration=0.1), "policy"),
        (
            "duration < 0",
            lambda c: smcsim.run_policy(c["model"], c["policy"], duration=-1),
            "duration",
        ),
        (
            "duration NaN",
            lambda c: smcsim.run_policy(c["model"], c["policy"], duration=NAN),
            "duration",
        ),
        (
            "duration a string",
            lambda c: smcsim.run_policy(c["model"], c["policy"], duration="1"),
            "duration",
        ),
        (
            "qpos0 too short",
            lambda c: smcsim.run_policy(c["model"], c["policy"], duration=0.1, qpos0=[0.0]),
            "qpos0",
        ),
        (
            "qvel0 NaN",
            lambda c: smcsim.run_policy(c["model"], c["policy"], duration=0.1, qvel0=[NAN, 0]),
            "qvel0",
        ),
        (
            "delay < 0",
            lambda c: smcsim.run_policy(c["model"], c["policy"], duration=0.1, delay_steps=-1),
            "delay_steps",
        ),
    ],
    "smcsim.adapters.policy.Policy.__call__": [
        ("qpos too short", lambda c: c["policy"](0.0, [0.0], [0.0]), "qpos"),
        ("qpos NaN", lambda c: c["policy"](0.0, [NAN, 0.0], [0.0, 0.0]), "qpos"),
        ("qvel 3-D", lambda c: c["policy"](0.0, [0.0, 0.0], np.zeros((1, 1, 2))), "qvel"),
        ("t a string", lambda c: c["policy"]("0", [0.0, 0.0], [0.0, 0.0]), "t"),
        ("t NaN", lambda c: c["policy"](NAN, [0.0, 0.0], [0.0, 0.0]), "t"),
    ],
    "smcsim.adapters.envs.load": [
        ("name unknown", lambda c: envs.load("nope"), "environment"),
        (
            "overrides a string",
            lambda c: envs.load("cartpole-balance", overrides="abc"),
            "overrides",
        ),
        ("seed a string", lambda c: envs.load("cartpole-balance", seed="x"), "seed"),
        ("seed < 0", lambda c: envs.load("cartpole-balance", seed=-1), "seed"),
        ("init_noise NaN", lambda c: envs.load("cartpole-balance", init_noise=NAN), "init_noise"),
        (
            "init_noise a string",
            lambda c: envs.load("cartpole-balance", init_noise="x"),
            "init_noise",
        ),
        ("init_noise < 0", lambda c: envs.load("cartpole-balance", init_noise=-1), "init_noise"),
    ],
    "dm_env step (CartPoleTask.before_step)": [
        ("a 2-vector", lambda c: c["env"].step(np.zeros(2)), "action"),
        ("NaN", lambda c: c["env"].step(np.array([NAN])), "action"),
        ("a string", lambda c: c["env"].step("a"), "action"),
    ],
    "smcsim.adapters.envs.rollout": [
        ("env a string", lambda c: envs.rollout("e", lambda ts: 0.0), "env"),
        ("act not callable", lambda c: envs.rollout(c["env"], 3), "act"),
    ],
    "smcsim.adapters.envs.controller_keys": [
        ("config a name", lambda c: envs.controller_keys("x"), "config"),
    ],
    "smcsim.adapters.envs.CartPoleTask": [
        ("config a name", lambda c: envs.CartPoleTask("x", plant=None, init_noise=0.0), "config"),
    ],
    "smcsim.adapters.gym.SmcsimEnv": [
        ("scenario unknown", lambda c: sgym.SmcsimEnv("nope"), "scenario"),
        ("overrides a list", lambda c: sgym.SmcsimEnv("vdp-track", overrides=[1]), "overrides"),
        ("vary a number", lambda c: sgym.SmcsimEnv("vdp-track", vary=3), "vary"),
        ("vary unknown", lambda c: sgym.SmcsimEnv("vdp-track", vary="zz=0:1"), "zz"),
        ("vary not per run", lambda c: sgym.SmcsimEnv("vdp-track", vary="duration=1:2"), "vary"),
        ("a gain", lambda c: sgym.SmcsimEnv("vdp-track", overrides={"kp": 1}), "kp"),
        ("render_mode", lambda c: sgym.SmcsimEnv("vdp-track", render_mode="human"), "render_mode"),
        ("rerun without rrd", lambda c: sgym.SmcsimEnv("vdp-track", render_mode="rerun"), "rrd"),
        ("width without frames", lambda c: sgym.SmcsimEnv("vdp-track", width=100), "width"),
        (
            "height 0",
            lambda c: sgym.SmcsimEnv("cartpole-swingup", render_mode="rgb_array", height=0),
            "height",
        ),
    ],
    "gymnasium reset (SmcsimEnv.reset)": [
        ("options", lambda c: _gym_env().reset(options={"x0": 1}), "options"),
    ],
    "gymnasium step (SmcsimEnv.step)": [
        ("a 2-vector", lambda c: _gym_env().step(np.zeros(2)), "action"),
        ("NaN", lambda c: _gym_env().step(np.array([NAN])), "action"),
        ("a string", lambda c: _gym_env().step("a"), "action"),
    ],
    "smcsim.adapters.gym.make": [
        ("id unknown", lambda c: sgym.make("smcsim/Nope-v0"), "smcsim/Nope-v0"),
        ("id a number", lambda c: sgym.make(3), "3"),
    ],
    "smcsim.adapters.gym.make_vec": [
        ("id unknown", lambda c: sgym.make_vec("CartPole-v1", 2), "CartPole-v1"),
        ("num_envs 0", lambda c: sgym.make_vec("smcsim/VanDerPol-v0", 0), "num_envs"),
    ],
    "smcsim.adapters.gym.SmcsimVectorEnv": [
        ("num_envs 0", lambda c: sgym.SmcsimVectorEnv(0, "vdp-track"), "num_envs"),
        ("num_envs a string", lambda c: sgym.SmcsimVectorEnv("2", "vdp-track"), "num_envs"),
        ("vary unknown", lambda c: sgym.SmcsimVectorEnv(2, "vdp-track", vary="zz=0:1"), "zz"),
        ("actions misshapen", lambda c: _gym_vec().step(np.zeros((3, 1))), "actions"),
        ("seeds too few", lambda c: _gym_vec().reset(seed=[1]), "seed"),
        ("options unknown", lambda c: _gym_vec().reset(options={"x": 1}), "options"),
    ],
    "smcsim.tuning.c1_schedule": [
        ("a string", lambda c: tuning.c1_schedule("x"), "t"),
        ("NaN", lambda c: tuning.c1_schedule(NAN), "t"),
        ("negative", lambda c: tuning.c1_schedule(-1), "t"),
    ],
    "smcsim.tuning.c2_schedule": [
        ("negative", lambda c: tuning.c2_schedule(-1), "t"),
    ],
    "smcsim.tuning.inertia_schedule": [
        ("k_max 0", lambda c: tuning.inertia_schedule(1, 0), "k_max"),
        ("i NaN", lambda c: tuning.inertia_schedule(NAN, 10), "i"),
        ("i past k_max", lambda c: tuning.inertia_schedule(20, 10), "i"),
    ],
    "smcsim.tuning.stability_bound": [
        ("NaN", lambda c: tuning.stability_bound(NAN), "w"),
        ("a string", lambda c: tuning.stability_bound("x"), "w"),
        ("|w| >= 1", lambda c: tuning.stability_bound(1.0), "w"),
    ],
    "smcsim.tuning.minimize": [
        ("cost not callable", lambda c: tuning.minimize(3, [(0, 1)]), "cost"),
        ("bounds reversed", lambda c: tuning.minimize(_quadratic, [(1, 0)]), "bound"),
        ("bounds NaN", lambda c: tuning.minimize(_quadratic, [(NAN, 1)]), "bound"),
        ("bounds misshapen", lambda c: tuning.minimize(_quadratic, [[0, 1, 2]]), "bounds"),
        ("method unknown", lambda c: tuning.minimize(_quadratic, [(0, 1)], method="x"), "method"),
        ("particles 1", lambda c: tuning.minimize(_quadratic, [(0, 1)], particles=1), "particles"),
        ("iters a string", lambda c: tuning.minimize(_quadratic, [(0, 1)], iters="3"), "iters"),
        ("w NaN", lambda c: tuning.minimize(_quadratic, [(0, 1)], w=NAN), "w"),
        ("c2 a string", lambda c: tuning.minimize(_quadratic, [(0, 1)], c2="x"), "c2"),
        ("vmax < 0", lambda c: tuning.minimize(_quadratic, [(0, 1)], vmax=-1), "vmax"),
        (
            "sigma 0",
            lambda c: tuning.minimize(_quadratic, [(0, 1)], method="cmaes", sigma=0),
            "sigma",
        ),
        ("seed a string", lambda c: tuning.minimize(_quadratic, [(0, 1)], seed="x"), "seed"),
        ("regroup < 0", lambda c: tuning.minimize(_quadratic, [(0, 1)], regroup=-1), "regroup"),
        ("budget 0", lambda c: tuning.minimize(_quadratic, [(0, 1)], budget=0), "budget"),
    ],
    "smcsim.tuning.tune": [
        ("config a name", lambda c: tuning.tune("vdp-track", "pid-smc", params=["kp"]), "config"),
        (
            "summary a string",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], summary="no"),
            "summary",
        ),
        (
            "no summary with validation runs",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], summary=False),
            "summary",
        ),
        ("params a string", lambda c: tuning.tune(c["config"], "pid-smc", params="kp"), "params"),
        ("params unknown", lambda c: tuning.tune(c["config"], "pid-smc", params=["zz"]), "tune zz"),
        (
            "particles 1",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], particles=1),
            "particles",
        ),
        (
            "seed a string",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], seed="x"),
            "seed",
        ),
        ("seed < 0", lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], seed=-1), "seed"),
        (
            "judge_defaults a string",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], judge_defaults="no"),
            "judge_defaults",
        ),
        (
            "bounds NaN",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], bounds={"kp": (NAN, 1)}),
            "kp",
        ),
        (
            "bounds a list",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], bounds=[(0, 1)]),
            "bounds",
        ),
        (
            "cases a dict",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], cases={"x10": 1}),
            "cases",
        ),
        (
            "weights a list",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], weights=[1]),
            "weights",
        ),
        (
            "a NaN weight",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], weights={"tv": NAN}),
            "weights tv",
        ),
        (
            "risk unknown",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], risk="x"),
            "risk",
        ),
        (
            "cost unknown",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], cost="x"),
            "cost",
        ),
        (
            "on_iteration not callable",
            lambda c: tuning.tune(c["config"], "pid-smc", params=["kp"], on_iteration=3),
            "on_iteration",
        ),
    ],
    "smcsim.tuning.validation_cases": [
        ("config a name", lambda c: tuning.validation_cases("x"), "config"),
    ],
    "smcsim.tuning.Space.make": [
        ("names a string", lambda c: tuning.Space.make("kp"), "params"),
        ("bounds NaN", lambda c: tuning.Space.make(["kp"], {"kp": (NAN, 1)}), "kp"),
        ("bounds not a pair", lambda c: tuning.Space.make(["kp"], {"kp": 3}), "bounds kp"),
        ("log a string", lambda c: tuning.Space.make(["kp"], log="kp"), "log"),
    ],
    "smcsim.tuning.TuningProblem": [
        ("config a name", lambda c: tuning.TuningProblem("x", "pid-smc", c["space"]), "config"),
        ("space a string", lambda c: tuning.TuningProblem(c["config"], "pid-smc", "kp"), "space"),
        (
            "cases a string",
            lambda c: tuning.TuningProblem(c["config"], "pid-smc", c["space"], "abc"),
            "cases",
        ),
        (
            "threads < 0",
            lambda c: tuning.TuningProblem(c["config"], "pid-smc", c["space"], threads=-1),
            "threads",
        ),
        (
            "a negative weight",
            lambda c: tuning.TuningProblem(c["config"], "pid-smc", c["space"], weights={"tv": -1}),
            "weights tv",
        ),
    ],
}

# public names that take no input of a user's: results and records the library returns,
# classes the library constructs itself, and constants
NOT_INPUTS = {
    "smcsim.SimResult": "a result smcsim.run and smcsim.simulate return",
    "smcsim.Status": "an enumeration of run outcomes",
    "smcsim.SimSpec": "built by smcsim.build; its fields are checked in tests/sim/test_spec.py",
    "smcsim.tuning.OptimizeResult": "a result minimize returns",
    "smcsim.tuning.Space": "built by Space.make (in the table)",
    "smcsim.adapters.envs.LoopPhysics": "built by envs.load from a compiled model",
    "smcsim.adapters.policy.Policy": "built by make_policy; its __call__ is in the table",
    "smcsim.adapters.gym.register": "takes no input (registers ENV_IDS)",
}


def _public_callables() -> list[str]:
    found = []
    for module, prefix in (
        (smcsim, "smcsim"),
        (envs, "smcsim.adapters.envs"),
        (policy, "smcsim.adapters.policy"),
        (sgym, "smcsim.adapters.gym"),
        (tuning, "smcsim.tuning"),
    ):
        for name in module.__all__:
            value = getattr(module, name)
            if callable(value) and not isinstance(value, dict):
                qualified = f"{prefix}.{name}"
                if module is policy and name in ("make_policy", "run_policy"):
                    qualified = f"smcsim.{name}"  # the same function as smcsim's
                found.append(qualified)
    return sorted(set(found))


def test_every_public_callable_has_bad_input_cases_or_takes_no_input():
    covered = set(CASES) | set(NOT_INPUTS)
    missing = [name for name in _public_callables() if name not in covered]
    assert not missing, f"public callables with no bad-input cases: {missing}"
    for name in CASES:
        if name.startswith("smcsim.") and "(" not in name:
            target = _resolve(name)
            assert callable(target), name


def _resolve(qualified: str):
    parts = qualified.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = __import__(".".join(parts[:cut]), fromlist=["_"])
        except ImportError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise AssertionError(qualified)


@pytest.mark.parametrize(
    ("function", "case"),
    [(f, k) for f, cases in CASES.items() for k in range(len(cases))],
    ids=[f"{f}: {c[0]}" for f, cases in CASES.items() for c in cases],
)
def test_a_bad_argument_is_a_type_or_value_error_naming_it(ctx, function, case):
    _, call, argument = CASES[function][case]
    with pytest.raises((TypeError, ValueError)) as err:
        call(ctx)
    assert argument in str(err.value), f"{function}: {err.value!r} does not name {argument!r}"
    assert err.type not in (IndexError, AttributeError, KeyError, ZeroDivisionError)


def test_each_signature_in_the_table_takes_the_arguments_it_is_called_with():
    """The table's argument names are the functions' own (a renamed parameter fails here)."""
    for name in ("smcsim.make_policy", "smcsim.run_policy", "smcsim.compute_metrics"):
        params = inspect.signature(_resolve(name)).parameters
        named = {arg for _, _, arg in CASES[name]}
        assert named <= set(params) | {"kp"}, (name, named - set(params))
