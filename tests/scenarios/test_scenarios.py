"""One invariant suite over every registered scenario and controller."""

import math

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.control.controllers import CONTROLLERS
from smcsim.result import Status
from smcsim.sim.metrics import METRIC_KEYS

SHORT = {
    "cartpole-balance": 2.0,
    "cartpole-balance-surface": 1.0,
    "cartpole-impulse": 1.5,
    "cartpole-swingup": 4.0,
    "cartpole-balance-rig": 2.0,
    "tank-leak": 60.0,
    "vdp-track": 3.0,
}
CASES = [(name, c) for name in SHORT for c in sc.SCENARIOS[name].controllers]


def short(name, **extra):
    return sc.load(name, {"duration": SHORT.get(name, 2.0), "transient": 0.5, **extra})


def test_every_scenario_and_controller_is_in_the_invariant_suite():
    assert set(SHORT) == set(sc.SCENARIOS)
    assert {"swingup"} < {c for _, c in CASES} and set(CONTROLLERS) < {c for _, c in CASES}
    for name in sc.SCENARIOS:
        assert sc.SCENARIOS[name].description


@pytest.mark.parametrize(("name", "controller"), CASES)
def test_invariants(name, controller):
    config = short(name)
    if controller == "swingup" and math.isinf(config["force_limit"]):
        with pytest.raises(ValueError, match="force_limit must be finite for the swing-up"):
            sc.run(config, controller)
        return
    result = sc.run(config, controller)
    nv = result.valid_samples[0]
    assert (nv == result.time.size) == (result.status[0] == Status.OK)
    assert np.all(np.isfinite(result.state[0, :nv]))
    assert np.all(np.isfinite(result.applied[0, :nv]))
    if result.control_limits is not None:
        lo, hi = result.control_limits
        assert np.all(result.applied[0, :nv] >= lo) and np.all(result.applied[0, :nv] <= hi)
    np.testing.assert_allclose(
        result.error[0, :nv], result.reference[0, :nv] - result.output[0, :nv]
    )
    if controller == "swingup":  # its command is saturated by design
        assert np.all(np.abs(result.control[0, :nv]) <= config["force_limit"])
    else:
        np.testing.assert_allclose(
            result.control[0, :nv],
            result.control_eq[0, :nv] + result.control_sw[0, :nv],
            atol=1e-9,
            rtol=1e-12,
        )
    metrics = sc.scenario_metrics(config, result)
    assert tuple(metrics)[: len(METRIC_KEYS)] == METRIC_KEYS
    for value in metrics.values():
        assert value is None or isinstance(value, bool) or math.isfinite(value)
    again = sc.run(config, controller)
    np.testing.assert_array_equal(result.state, again.state)  # deterministic, same machine


def test_noise_runs_are_seeded():
    config = short("vdp-track", noise_std=2.0, seed=7)
    a, b = sc.run(config), sc.run(config)
    np.testing.assert_array_equal(a.state, b.state)
    c = sc.run(short("vdp-track", noise_std=2.0, seed=8))
    assert not np.array_equal(a.state, c.state)


def test_limits_may_be_infinite_and_true_parameters_nan():
    config = sc.load("cartpole-balance", {"force_limit": "inf", "true_pole_mass": "nan"})
    assert math.isinf(config["force_limit"]) and math.isnan(config["true_pole_mass"])


def test_unknown_key_lists_the_valid_keys():
    with pytest.raises(ValueError, match=r"unknown parameter 'kpp'.*valid keys: .*kp"):
        sc.load("cartpole-balance", {"kpp": "1"})


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("kd", "0", r"kd must lie in \(0, 1e\+06\]"),
        ("alpha", "2.5", r"alpha must lie in \[0, 2\]"),
        ("phi", "-1", r"phi must lie in \(0, 1e\+06\]"),
        ("duration", "abc", "duration must be a float"),
        ("dist", "gust", "dist must be one of none, sine"),
        ("dist_channel", "wheel", "dist_channel must be one of pole, cart, tip"),
        ("control_period", "0.0015", "integer multiple"),
        ("physics_step", "1e-9", r"physics_step must lie in \[1e-05, inf\)"),
        ("duration", "inf", r"duration must lie in \(0, inf\), got inf"),
        ("control_period", "inf", r"control_period must lie in \(0, inf\)"),
        ("kd", "nan", "kd must be a number, got nan"),
        ("true_pole_mass", "-0.1", r"true_pole_mass must lie in \(0, 1e\+06\]"),
        ("theta0", "1e308", r"theta0 must lie in \[-100, 100\], got 1e\+308"),
        ("theta_dot0", "-2e3", r"theta_dot0 must lie in \[-1000, 1000\]"),
        ("kp", "1e9", r"kp must lie in \(0, 1e\+06\]"),
        ("force_limit", "0", r"force_limit must lie in \(0, inf\]"),
    ],
)
def test_bad_values_are_clear_errors(key, value, message):
    with pytest.raises(ValueError, match=message):
        sc.load("cartpole-balance", {key: value})


def test_a_trace_too_large_for_memory_is_refused_before_running():
    with pytest.raises(ValueError, match="GiB of trace; shorten duration"):
        sc.run(sc.load("vdp-track", {"duration": "1e9"}))


def test_unknown_scenario_and_controller():
    with pytest.raises(ValueError, match="unknown scenario 'x'; scenarios: cartpole-balance"):
        sc.load("x")
    with pytest.raises(ValueError, match="unknown controller 'mpc'"):
        sc.run(short("vdp-track"), "mpc")


def test_batch_keys_are_checked():
    config = short("vdp-track")
    with pytest.raises(ValueError, match="cannot vary per run"):
        sc.run(config, n=2, batch={"duration": np.array([1.0, 2.0])})
    with pytest.raises(ValueError, match=r"must have shape \(2,\)"):
        sc.run(config, n=2, batch={"kp": np.array([1.0, 2.0, 3.0])})
    with pytest.raises(ValueError, match="kd must lie in"):
        sc.run(config, n=2, batch={"kd": np.array([1.0, 0.0])})


def test_model_mismatch_changes_the_plant_not_the_model():
    config = short("cartpole-balance", dist="none")
    base = sc.run(config)
    heavy = sc.run(short("cartpole-balance", dist="none", true_pole_mass=0.2))
    assert not np.array_equal(base.state, heavy.state)
    assert heavy.status[0] == Status.OK


def test_paper_table_is_attached_to_cartpole_balance():
    table = sc.SCENARIOS["cartpole-balance"].paper_table
    assert table["pid-smc"]["rise_time_s"] == 0.02
    assert table["smc"]["settling_time_s"] == 0.55


def test_a_scenarios_schema_is_a_new_dict_each_call():
    # built once per scenario, but a caller's changes never reach the next caller
    scenario = sc.SCENARIOS["vdp-track"]
    first = scenario.schema()
    first.pop("kp")
    first["duration"] = None
    again = scenario.schema()
    assert "kp" in again and again["duration"].default == 20.0
    assert sc.load("vdp-track")["duration"] == 20.0


def test_an_unset_true_parameter_is_the_controller_models_value():
    """``cart_mass=2`` alone: the true cart is 2 kg too (not the MJCF's 1 kg), the same run
    as with ``true_cart_mass=2`` said outright."""
    alone = sc.build(sc.load("cartpole-balance", {"cart_mass": 2.0, "duration": 1.0}), "pid-smc")
    assert float(np.ravel(alone.spec.plant.effective_params().cart_mass)[0]) == 2.0
    said = sc.load("cartpole-balance", {"cart_mass": 2.0, "true_cart_mass": 2.0, "duration": 1.0})
    a = sc.run(sc.load("cartpole-balance", {"cart_mass": 2.0, "duration": 1.0}), "pid-smc")
    b = sc.run(said, "pid-smc")
    np.testing.assert_array_equal(a.state, b.state)
    nominal = sc.run(sc.load("cartpole-balance", {"duration": 1.0}), "pid-smc")
    assert not np.array_equal(a.state, nominal.state)


def test_each_family_declares_its_held_out_cases_and_view_and_they_are_valid():
    """A plant family is one record: the tuner's held-out cases and the viewer's scene
    come from it, and every held-out case is a valid override of each of its scenarios."""
    from smcsim.scenarios.core import SCENES
    from smcsim.tuning import validation_cases

    families = {s.family.name for s in sc.SCENARIOS.values()}
    assert families == {"cartpole", "tank", "vdp"}
    for scenario in sc.SCENARIOS.values():
        config = sc.load(scenario.name)
        cases = validation_cases(config)
        assert cases and cases == scenario.family.held_out(config)
        for case in cases:
            config.with_overrides(case)  # raises on an unknown key or a value out of range
        assert scenario.family.view.scene in SCENES
        setup = sc.build(config, scenario.default_controller)
        assert setup.spec.meta["scene"] == scenario.family.view.scene
    with pytest.raises(ValueError, match=r"View\.scene must be one of mujoco, vessel, state"):
        sc.View("cartoon")
