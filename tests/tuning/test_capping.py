"""Stop rules in the engine, and the tuning cost capped at each particle's best."""

from __future__ import annotations

import numpy as np
import pytest

import smcsim
from smcsim.result import Status
from smcsim.sim.engine import simulate
from smcsim.tuning import tune
from smcsim.tuning.cap import CostCap, quadratic_cost
from smcsim.tuning.optimizers import minimize
from smcsim.tuning.problem import Space, TuningProblem

STOP = (1, 3)


def _stop_some(n: int, calls: list):
    """A rule that stops runs ``STOP`` at its first call and records its windows."""

    def rule(k0, k1, signals, alive):
        calls.append((k0, k1, {name: a.shape for name, a in signals.items()}))
        mask = np.zeros(n, dtype=bool)
        if len(calls) == 1:
            mask[list(STOP)] = True
        return mask

    return rule


@pytest.mark.parametrize(
    ("name", "duration", "compiled", "checks"),
    [
        ("cartpole-balance", 1.0, None, 100),
        ("vdp-track", 10.0, None, 20),
        ("vdp-track", 10.0, False, 100),
    ],
)
def test_a_stop_rule_ends_runs_and_leaves_the_others_untouched(name, duration, compiled, checks):
    # cartpole and vdp with compiled=False: the Python loop; vdp: the compiled one
    config = smcsim.load(name, {"duration": duration})
    n = 6
    setup = smcsim.build(config, "pid-smc", n=n, batch={"kp": np.linspace(20, 120, n)})
    free = simulate(setup.spec, setup.controller, compiled=compiled)
    calls: list = []
    cut = simulate(setup.spec, setup.controller, compiled=compiled, stop=_stop_some(n, calls))
    nt = free.time.size
    every = nt // checks
    assert [(k0, k1) for k0, k1, _ in calls] == [(k, k + every) for k in range(0, nt, every)]
    assert all(shape == (n, every) for _, _, shapes in calls for shape in shapes.values())
    for i in range(n):
        if i in STOP:
            assert cut.status[i] == Status.STOPPED and cut.valid_samples[i] == every
            assert np.array_equal(cut.output[i, :every], free.output[i, :every])
            assert np.isnan(cut.output[i, every:]).all() and np.isnan(cut.state[i, every:]).all()
        else:
            assert cut.status[i] == free.status[i] == Status.OK
            assert np.array_equal(cut.state[i], free.state[i])
            assert np.array_equal(cut.applied[i], free.applied[i])


def test_a_stop_rule_returning_the_wrong_shape_is_refused():
    setup = smcsim.build(smcsim.load("vdp-track", {"duration": 1.0}), "pid-smc", n=3)
    with pytest.raises(ValueError, match=r"one bool per run, shape \(3,\)"):
        simulate(
            setup.spec, setup.controller, stop=lambda k0, k1, s, alive: np.zeros(2, dtype=bool)
        )


@pytest.mark.parametrize(
    "weights", [{}, {"tv": 0.01, "effort": 1e-4}, {"chatter": 0.01, "effort": 1e-4}]
)
def test_a_capped_point_costs_more_than_its_bound_and_the_others_their_full_cost(weights):
    # two cases that need separate engine calls (noise is not per run): a point past its
    # bound after the first skips the second
    config = smcsim.load("vdp-track", {"duration": 5.0})
    space = Space.make(["kp", "kd"])
    cases = [{"x10": -0.1}, {"noise_std": 0.05}]
    problem = TuningProblem(config, "pid-smc", space, cases, weights=weights)
    rng = np.random.default_rng(1)
    values = np.column_stack([rng.uniform(5, 200, 12), rng.uniform(0.2, 5, 12)])
    full = problem.score(values)
    bound = np.where(np.arange(12) % 2 == 0, 0.3 * full, 2.0 * full)
    bound[1] = np.inf
    before = problem.stopped_points
    capped = problem.score(values, bound=bound)
    low = bound < full
    assert np.all(capped[low] > bound[low]) and np.all(capped[low] <= full[low])
    assert np.array_equal(capped[~low], full[~low])  # common random numbers: same noise
    stopped = problem.stopped_points - before
    if "chatter" in weights:  # counted as 0 by the cap: a point may pass its bound only late
        assert stopped <= np.count_nonzero(low)
    else:
        assert stopped == np.count_nonzero(low)


def test_capped_tuning_takes_exactly_the_uncapped_steps():
    config = smcsim.load("cartpole-balance", {"duration": 2.0})
    kwargs = dict(params=["kp", "kd", "k"], particles=10, iters=6, seed=3, validation=[])
    full, full_res, _ = tune(config, "pid-smc", cap=False, **kwargs)
    capped, capped_res, _ = tune(config, "pid-smc", **kwargs)  # on by default for MuJoCo
    assert capped["cap"] is True and full["cap"] is False
    assert capped["best_gains"] == full["best_gains"]
    assert capped["best_cost"] == full["best_cost"]
    assert [h["best"] for h in capped["history"]] == [h["best"] for h in full["history"]]
    pairs = zip(capped_res.positions, full_res.positions, strict=True)
    assert all(np.array_equal(a, b) for a, b in pairs)
    stats, base = capped["capping"], full["capping"]
    assert stats["points_stopped_early"] > 0 and base["points_stopped_early"] == 0
    assert stats["periods_simulated_fraction"] < 0.8 * base["periods_simulated_fraction"]
    # a capped cost is a lower bound: the history's mean can only drop
    assert all(
        c["mean"] <= f["mean"] for c, f in zip(capped["history"], full["history"], strict=True)
    )


def test_capping_is_on_only_where_exact():
    vdp = smcsim.load("vdp-track", {"duration": 1.0})
    kwargs = dict(params=["kp"], particles=4, iters=2, validation=[])
    assert tune(vdp, "pid-smc", **kwargs)[0]["capping"]["enabled"] is True
    assert tune(vdp, "pid-smc", cap=False, **kwargs)[0]["cap"] is False
    assert tune(vdp, "pid-smc", method="cmaes", **kwargs)[0]["cap"] is False
    swing = smcsim.load("cartpole-swingup", {"duration": 0.5})
    assert tune(swing, "swingup", cost="swingup", **kwargs)[0]["cap"] is False
    with pytest.raises(ValueError, match="capping needs a swarm optimizer"):
        tune(vdp, "pid-smc", method="de", cap=True, **kwargs)
    with pytest.raises(ValueError, match="cap needs a swarm method"):
        minimize(lambda x: np.sum(x**2, axis=1), [[-1, 1]], method="cmaes", cap=True)


def test_the_swarm_passes_each_particles_best_as_its_bound():
    seen = []

    def cost(x, bound=None):
        seen.append(None if bound is None else bound.copy())
        return np.sum(x**2, axis=1)

    res = minimize(cost, [[-2, 2], [-2, 2]], method="pso", particles=6, iters=5, cap=True)
    assert seen[0] is None and all(b is not None for b in seen[1:])
    best = np.full(6, np.inf)
    for k, x in enumerate(res.positions):
        if k > 0:
            assert np.array_equal(seen[k], best)
        best = np.minimum(best, np.sum(x**2, axis=1))


def _group_cost(result, runs, k1, dt, **weights):
    """The quadratic cost runs ``runs`` of a free run have run up by sample ``k1``."""
    return quadratic_cost(result.error[runs, :k1], result.applied[runs, :k1], dt, **weights).sum()


@pytest.mark.parametrize(("compiled", "checks"), [(None, 20), (False, 100)])
@pytest.mark.parametrize("weights", [{}, {"tv": 0.01, "effort": 1e-4}])
def test_a_cost_cap_stops_a_group_at_the_first_window_past_its_room(compiled, checks, weights):
    # groups of two runs: one never capped, one past its room in its fourth window, one
    # whose room is below its first window's cost
    config = smcsim.load("vdp-track", {"duration": 10.0})
    n, dt = 6, config["control_period"]
    setup = smcsim.build(config, "pid-smc", n=n, batch={"kp": np.linspace(20, 120, n)})
    free = simulate(setup.spec, setup.controller, compiled=compiled)
    every = free.time.size // checks
    third, fourth = (_group_cost(free, [2, 3], w * every, dt, **weights) for w in (3, 4))
    first = _group_cost(free, [4, 5], every, dt, **weights)
    room = np.array([np.inf, (third + fourth) / 2, first / 2])
    cap = CostCap(room, dt, group=2, **weights)
    cut = simulate(setup.spec, setup.controller, compiled=compiled, stop=cap)
    assert cut.status == (Status.OK,) * 2 + (Status.STOPPED,) * 4
    assert list(cut.valid_samples) == [free.time.size] * 2 + [4 * every] * 2 + [every] * 2
    np.testing.assert_array_equal(cut.state[:2], free.state[:2])
    np.testing.assert_array_equal(cut.error[2:4, : 4 * every], free.error[2:4, : 4 * every])
    # the cost of the samples kept passes the room
    assert _group_cost(cut, [2, 3], 4 * every, dt, **weights) > room[1]


@pytest.mark.parametrize("compiled", [None, False])
def test_a_run_that_diverges_leaves_its_groups_sum(compiled):
    # run 0 diverges (kd 1e-9: the equivalent control blows up) after running up a cost
    # far above run 1's whole cost; the room lies between run 1's cost and the two summed.
    # Counted, the diverged run's samples would stop run 1, whose cost is below the room
    config = smcsim.load("vdp-track", {"duration": 4.0})
    dt, effort = config["control_period"], 1e-3
    batch = {"kd": np.array([1e-9, 1.0])}
    setup = smcsim.build(config, "pid-smc", n=2, batch=batch)
    free = simulate(setup.spec, setup.controller, compiled=compiled)
    assert free.status == (Status.DIVERGED, Status.OK)
    diverged = _group_cost(free, [0], free.valid_samples[0], dt, effort=effort)
    whole = _group_cost(free, [1], free.time.size, dt, effort=effort)
    assert diverged > 10 * whole
    cap = CostCap([2 * whole], dt, group=2, effort=effort)
    cut = simulate(setup.spec, setup.controller, compiled=compiled, stop=cap)
    assert cut.status == free.status
    np.testing.assert_array_equal(cut.state[1], free.state[1])


def test_a_cost_cap_is_checked_before_any_work():
    setup = smcsim.build(smcsim.load("vdp-track", {"duration": 1.0}), "pid-smc", n=4)
    with pytest.raises(ValueError, match="the stop rule covers 3 runs; the simulation has 4"):
        simulate(setup.spec, setup.controller, stop=CostCap(np.ones(3), 0.01))
    with pytest.raises(ValueError, match="cost cap room must be a number"):
        CostCap([np.nan], 0.01)
    with pytest.raises(ValueError, match=r"cost cap dt must lie in \(0, inf\)"):
        CostCap([1.0], 0.0)
    with pytest.raises(ValueError, match=r"cost cap tv must lie in \[0, inf\)"):
        CostCap([1.0], 0.01, tv=-1.0)
    with pytest.raises(ValueError, match="cost cap group must be a whole number >= 1"):
        CostCap([1.0], 0.01, group=0)


def test_the_chatter_weight_adds_the_steady_control_variation_to_the_cost():
    """cost(chatter = w) - cost() is w times the run's control_tv_steady, the metric that
    leaves out the sampled transient (sign switching, so there is chattering to weigh)."""
    config = smcsim.load("vdp-track", {"duration": 4.0, "switching": "sign"})
    space = Space.make(["kp", "k"])
    values = np.array([[105.0, 35.0]])
    plain = TuningProblem(config, "pid-smc", space, [{}]).score(values)
    weighed = TuningProblem(config, "pid-smc", space, [{}], weights={"chatter": 0.5}).score(values)
    setup = smcsim.build(config.with_overrides({"kp": 105.0, "k": 35.0}), "pid-smc")
    metrics = smcsim.scenario_metrics(config, simulate(setup.spec, setup.controller))
    assert metrics["control_tv_steady"] > 1.0
    assert weighed[0] - plain[0] == pytest.approx(0.5 * metrics["control_tv_steady"], rel=1e-9)
    with pytest.raises(ValueError, match="weights: reach, tv, effort, chatter"):
        TuningProblem(config, "pid-smc", space, [{}], weights={"wobble": 1.0})


def test_the_ptp_weight_adds_the_final_windows_peak_to_peak_error_to_the_cost():
    """cost(ptp = w) - cost() is w times the run's final_error_ptp (the limit cycle over
    the final success window), and a scenario without a success window refuses it."""
    config = smcsim.load("vdp-track", {"duration": 8.0})
    space = Space.make(["kp", "k"])
    values = np.array([[105.0, 35.0]])
    plain = TuningProblem(config, "pid-smc", space, [{}]).score(values)
    weighed = TuningProblem(config, "pid-smc", space, [{}], weights={"ptp": 100.0}).score(values)
    setup = smcsim.build(config.with_overrides({"kp": 105.0, "k": 35.0}), "pid-smc")
    metrics = smcsim.scenario_metrics(config, simulate(setup.spec, setup.controller))
    assert metrics["final_error_ptp"] > 1e-4
    assert weighed[0] - plain[0] == pytest.approx(100.0 * metrics["final_error_ptp"], rel=1e-9)
