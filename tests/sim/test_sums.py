"""Runs summed instead of traced: the compiled loop's running sums are its trace's sums
(smcsim.sim.sums.from_trace, bit for bit), they need no trace limit, and the tuner's cost
and cost cap read the same numbers from them."""

from __future__ import annotations

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.result import Status
from smcsim.sim import engine, sums
from smcsim.sim.engine import simulate, simulate_sums
from smcsim.tuning.cap import CostCap, quadratic_cost

TERMS = ("ise", "effort", "tv", "chatter", "cart", "ptp", "reach")

CASES = [
    # (scenario, overrides, controller, batch): Van der Pol's last run diverges
    ("vdp-track", {"duration": 4.0, "transient": 1.0}, "pid-smc", {"dist_amp": [1, 5, 1e6]}),
    ("tank-leak", {"duration": 60.0, "transient": 20.0}, "pid-smc", {"ki": [4.2, 1.0, 30.0]}),
    ("cartpole-balance", {"plant": "twin", "duration": 3.0}, "pid-smc", {"k": [5.0, 1.0, 20.0]}),
    ("cartpole-balance-rig", {"plant": "twin", "duration": 4.0}, "pid-smc", None),
]


def _setup(name, overrides, controller, batch):
    config = sc.load(name, overrides)
    batch = batch or {"true_pole_mass": [0.1, 0.13, 0.07]}
    arrays = {k: np.asarray(v, dtype=float) for k, v in batch.items()}
    return config, sc.build(config, controller, n=len(next(iter(arrays.values()))), batch=arrays)


def _windows(config):
    return float(config["transient"]), sc.final_window(config)


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_the_loops_sums_are_its_traces_sums_bit_for_bit(case):
    config, setup = _setup(*case)
    late, window = _windows(config)
    assert engine.compiles_whole_loop(setup.spec, setup.controller)
    traced = simulate(setup.spec, setup.controller)
    summed = simulate_sums(setup.spec, setup.controller, late=late, window=window)
    assert summed.status == traced.status
    np.testing.assert_array_equal(summed.valid_samples, traced.valid_samples)
    cart = traced.state_of("cart_position_m") if "cart_position_m" in traced.state_names else None
    raw = sums.from_trace(
        traced.error,
        traced.applied,
        traced.sliding,
        cart,
        traced.valid_samples,
        traced.boundary_layer,
        sums.SumWindows.of(traced.time, late, window),
    )
    reference = sums.finish(raw, traced.control_period, traced.time.size)
    for term in TERMS:
        np.testing.assert_array_equal(getattr(summed, term), reference[term], err_msg=term)
    # the sums are the quantities they name, on the runs that went the distance
    ok = np.array([s == Status.OK for s in traced.status])
    dt = traced.control_period
    expect = quadratic_cost(traced.error[ok], traced.applied[ok], dt, tv=1.0)
    expect -= quadratic_cost(traced.error[ok], traced.applied[ok], dt)
    np.testing.assert_allclose(summed.tv[ok], expect, rtol=1e-12)
    np.testing.assert_allclose(summed.ise[ok], dt * np.sum(traced.error[ok] ** 2, axis=1))
    inside = sc.in_final_window(config, traced.time)
    np.testing.assert_allclose(summed.ptp[ok], np.ptp(traced.error[ok][:, inside], axis=1))
    if case[0] == "vdp-track":
        assert traced.status[-1] == Status.DIVERGED and traced.valid_samples[-1] < traced.time.size


def test_the_python_loop_sums_its_trace_alike():
    config, setup = _setup(*CASES[0])
    late, window = _windows(config)
    compiled = simulate_sums(setup.spec, setup.controller, late=late, window=window)
    python = simulate_sums(setup.spec, setup.controller, late=late, window=window, compiled=False)
    assert python.status == compiled.status
    for term in TERMS:
        np.testing.assert_allclose(getattr(python, term), getattr(compiled, term), rtol=1e-9)


def test_summed_runs_need_no_trace_limit(monkeypatch):
    _config, setup = _setup(*CASES[1])
    monkeypatch.setattr(engine, "MAX_TRACE_BYTES", 1024)
    with pytest.raises(ValueError, match="GiB of trace"):
        simulate(setup.spec, setup.controller)
    with pytest.raises(ValueError, match="GiB of trace"):  # the Python loop traces
        simulate_sums(setup.spec, setup.controller, compiled=False)
    assert simulate_sums(setup.spec, setup.controller).n == 3


def test_the_cost_cap_stops_the_same_runs_from_sums_as_from_signals():
    config = sc.load("vdp-track", {"duration": 4.0})
    gains = np.array([0.5, 1.0, 2.0, 5.0, 10.0, 20.0])
    setup = sc.build(config, "pid-smc", n=gains.size, batch={"k": gains})
    free = simulate(setup.spec, setup.controller)
    full = quadratic_cost(free.error, free.applied, free.control_period, tv=0.01, effort=0.001)
    room = np.full(gains.size, np.median(full))

    def cap():
        return CostCap(room, free.control_period, tv=0.01, effort=0.001)

    traced = simulate(setup.spec, setup.controller, stop=cap())
    summed = simulate_sums(setup.spec, setup.controller, stop=cap())
    assert summed.status == traced.status
    assert Status.STOPPED in summed.status and Status.OK in summed.status
    np.testing.assert_array_equal(summed.valid_samples, traced.valid_samples)


def test_a_stop_rule_of_traces_is_refused_for_summed_runs_before_work():
    _config, setup = _setup(*CASES[0])
    with pytest.raises(TypeError, match="runs without a trace"):
        simulate_sums(setup.spec, setup.controller, stop=lambda k0, k1, s, alive: ~alive)
    with pytest.raises(ValueError, match="window must be"):
        simulate_sums(setup.spec, setup.controller, window=(1.0,))
    with pytest.raises(ValueError, match="late"):
        simulate_sums(setup.spec, setup.controller, late=-1.0)


def test_the_tuners_cost_is_the_traced_formula():
    from smcsim.tuning import TuningProblem
    from smcsim.tuning.problem import Space

    config = sc.load("tank-leak", {"duration": 200.0, "transient": 50.0})
    weights = {"effort": 1e-6, "chatter": 3e-4, "tv": 1e-5, "ptp": 0.1, "reach": 0.01}
    problem = TuningProblem(config, "pid-smc", Space.make(["ki", "k"]), weights=weights)
    gains = np.array([[4.2, 1.0], [2.0, 0.5], [8.0, 3.0]])
    cost = problem.score(gains)
    setup = sc.build(config, "pid-smc", n=3, batch={"ki": gains[:, 0], "k": gains[:, 1]})
    r = simulate(setup.spec, setup.controller)
    dt = r.control_period
    late = r.time >= config["transient"]
    window = sc.in_final_window(config, r.time)
    inside = np.abs(r.sliding) <= r.boundary_layer[:, None]
    expect = (
        dt * np.sum(r.error**2, axis=1)
        + weights["tv"] * np.sum(np.abs(np.diff(r.applied, axis=1)), axis=1)
        + weights["effort"] * dt * np.sum(r.applied**2, axis=1)
        + weights["chatter"] * np.sum(np.abs(np.diff(r.applied[:, late], axis=1)), axis=1)
        + weights["ptp"] * np.ptp(r.error[:, window], axis=1)
        + weights["reach"] * dt * np.where(inside.any(axis=1), inside.argmax(axis=1), r.time.size)
    )
    assert all(s == Status.OK for s in r.status)
    np.testing.assert_allclose(cost, expect, rtol=1e-10)


def test_a_tuning_population_is_capped_only_where_its_loop_keeps_a_trace():
    from smcsim.tuning import TuningProblem
    from smcsim.tuning.problem import Space

    for overrides, capped in (
        ({}, False),
        ({"noise_x1": 0.001}, False),
        ({"delay_steps": 1}, True),
    ):
        problem = TuningProblem(sc.load("vdp-track", overrides), "pid-smc", Space.make(["k"]))
        if capped:
            with pytest.raises(ValueError, match="GiB of trace"):
                problem.check_population(100_000)
        else:
            problem.check_population(100_000)  # the compiled loop keeps sums
    swing = TuningProblem(
        sc.load("cartpole-swingup", {"plant": "twin"}),
        "swingup",
        Space.make(["swing_energy_gain"]),
        cost="swingup",
    )
    with pytest.raises(ValueError, match="GiB of trace"):  # its cost reads the trace
        swing.check_population(100_000)
