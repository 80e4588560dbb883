"""A user's policy through a study: the library's own law wrapped as a policy gets the
same rows as the law itself on the same draw, and a bad policy is refused in one line."""

from __future__ import annotations

import csv
import textwrap

import numpy as np
import pytest

from smcsim.cli import main
from smcsim.study import Study, run_study, summarize

WRAPPED = '''
import numpy as np
from smcsim import scenarios as sc
from smcsim.adapters.interface import Interface


def make(config):
    """The scenario's PID-SMC as a policy: the observation's angle and rate in, the
    action out (the interface's scaling of the clipped force)."""
    spec = sc.build(config, "pid-smc").spec
    interface = Interface.of(config, spec)
    memory = {}

    def policy(obs):
        n = obs.shape[0]
        if "law" not in memory:
            memory["law"] = sc.build(config, "pid-smc", n=n).controller
            memory["state"], memory["k"] = memory["law"].init(n), 0
        t = memory["k"] * config["control_period"]
        out, memory["state"] = memory["law"].step(
            memory["state"], t, obs[:, 1], obs[:, 3], (0.0, 0.0, 0.0)
        )
        memory["k"] += 1
        return interface.action_of(np.clip(out.u, *interface.limits))

    return policy


def linear(config):
    """A state feedback in the docs' style: u = -K x, K on the normalised action."""
    gain = np.array([0.0, 6.0, 0.0, 0.6])
    return lambda obs: np.clip(obs @ gain, -1, 1)[:, None]


def wrong_shape(config):
    return lambda obs: np.zeros((obs.shape[0], 3))


def not_finite(config):
    return lambda obs: np.full((obs.shape[0], 1), np.nan)


def raises(config):
    raise RuntimeError("no weights file")


def not_callable(config):
    return 3
'''

# a limit of 64 N scales an action exactly (a power of two): the wrapped law commands the
# law's own forces to the bit, so its rows are the law's rows, not rows a rounding away
OVERRIDES = {"force_limit": 64.0}
VARY = ("true_pole_mass=*0.5:1.5", "true_pole_com=*0.8:1.2", "delay_periods=0:2")


@pytest.fixture
def policies(tmp_path, monkeypatch):
    (tmp_path / "my_policies.py").write_text(textwrap.dedent(WRAPPED))
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_the_library_law_as_a_policy_gets_the_laws_rows_on_the_same_draw(policies):
    study = Study(
        "cartpole-balance",
        OVERRIDES,
        ("pid-smc", "policy:my_policies:make"),
        VARY,
        samples=24,
        seed=7,
    )
    outcome = run_study(study)
    law = [r for r in outcome.rows if r["controller"] == "pid-smc"]
    mine = [r for r in outcome.rows if r["controller"] == "policy:my_policies:make"]
    assert len(law) == len(mine) == 24
    assert 0 < sum(r["success"] for r in law) < 24  # the draw has failures to agree on
    for a, b in zip(law, mine, strict=True):
        assert a["sample"] == b["sample"] and a["status"] == b["status"]
        assert a["success"] == b["success"]
        for key in ("final_max_abs_error", "ise", "max_abs_u"):
            assert b[key] == a[key]
    summary = summarize(outcome.rows, outcome.design, study.controllers, "final_max_abs_error")
    rates = {c: summary[c]["success_rate"] for c in study.controllers}
    assert rates["pid-smc"] == rates["policy:my_policies:make"]


def test_robust_puts_a_policy_beside_the_laws_in_one_table_and_csv(policies, tmp_path, capsys):
    out = tmp_path / "rows.csv"
    argv = ["robust", "cartpole-balance", "--set", "force_limit=64", "--controller", "pid-smc"]
    argv += ["--policy", "my_policies:make", "--policy", "my_policies:linear"]
    argv += ["--vary", "true_pole_mass=*0.5:1.5", "delay_periods=0:2"]
    assert main([*argv, "--samples", "12", "--csv", str(out)]) == 0
    text = capsys.readouterr().out
    assert "pid-smc" in text and "policy:my_policies:linear" in text
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    by = {}
    for row in rows:
        by.setdefault(row["controller"], []).append(row)
    assert set(by) == {"pid-smc", "policy:my_policies:make", "policy:my_policies:linear"}
    # the law wrapped as a policy: the law's verdicts and metrics, sample by sample
    for a, b in zip(by["pid-smc"], by["policy:my_policies:make"], strict=True):
        assert (a["sample"], a["success"], a["status"]) == (b["sample"], b["success"], b["status"])
        for key in ("ise", "final_max_abs_error", "max_abs_u"):
            assert b[key] == a[key]
    assert sum(r["success"] == "true" for r in by["pid-smc"]) < 12


def test_a_bad_policy_is_a_value_error_in_python_before_any_run(policies):
    study = Study("cartpole-balance", OVERRIDES, ("policy:my_policies:not_finite",), VARY, 4)
    with pytest.raises(ValueError, match="non-finite"):
        study.design()


@pytest.mark.parametrize(
    ("name", "said"),
    [
        ("my_policies:wrong_shape", "shape"),
        ("my_policies:not_finite", "non-finite"),
        ("my_policies:raises", "RuntimeError: no weights file"),
        ("my_policies:not_callable", "not a callable"),
        ("my_policies:missing", "no callable 'missing'"),
        ("no_such_module:make", "cannot import"),
        ("my_policies", "module:factory"),
    ],
)
def test_a_bad_policy_is_one_line_and_exit_2_before_any_run(policies, tmp_path, capsys, name, said):
    out = tmp_path / "rows.csv"
    argv = ["robust", "cartpole-balance", "--set", "force_limit=50", "--policy", name]
    code = main([*argv, "--vary", "true_pole_mass=*0.7:1.3", "--samples", "4", "--csv", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and said in err[0] and name in err[0]
    assert not out.exists()


def test_a_policy_on_a_scenario_without_an_actuator_limit_is_refused(policies, capsys):
    argv = ["robust", "cartpole-balance", "--policy", "my_policies:linear"]
    assert main([*argv, "--vary", "true_pole_mass=*0.7:1.3", "--samples", "2"]) == 2
    assert "force_limit" in capsys.readouterr().err


def test_the_policy_sees_the_environments_observation(policies):
    from smcsim.adapters import gym as sgym
    from smcsim.adapters.external import policy_setup
    from smcsim.scenarios import load

    config = load("cartpole-balance", OVERRIDES)
    setup = policy_setup(config, "my_policies:linear")
    env = sgym.SmcsimEnv("cartpole-balance")
    obs, _ = env.reset(seed=0)
    x0 = setup.spec.x0
    seen = setup.controller.interface.observe(np.zeros(1), x0, x0[:, 1], np.zeros((1, 3)))
    np.testing.assert_array_equal(seen[0], obs)
    assert env.observation_space.contains(seen[0])
