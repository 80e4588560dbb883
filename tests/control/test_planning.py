"""The swing-up planner: its plans keep their limits and end upright at rest, the compiled
planner makes the numpy reference's plans, and a tracked plan swings the pole up when the
plan says on the engine the model describes."""

from __future__ import annotations

from math import inf

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.control.planning import REST, WARM_BAND, PlanCost, SwingUpPlanner
from smcsim.control.swingup import SwingUpController
from smcsim.plants.cartpole import TRACK_MARGIN_M, CartPoleParams, wrap_angle

OURS = CartPoleParams()
LONG = CartPoleParams(pole_mass=0.1, pole_inertia=0.1 / 12, pole_com=0.5, gravity=9.81)
# hanging at rest, and two starts off it (asymmetric: no mirror plan of equal cost)
STARTS = np.array(
    [
        [0.0, np.pi, 0.0, 0.0],
        [0.05, np.pi + 0.05, -0.05, 0.1],
        [-0.1, np.pi - 0.1, 0.0, -0.2],
    ]
)
# a start the grid of first guesses plans from: off hanging at rest by more than WARM_BAND
FAR = np.array([0.3, np.pi - 0.4, 0.2, -0.5])


@pytest.mark.parametrize(("params", "track"), [(OURS, 1.5), (LONG, 1.8)], ids=["ours", "long"])
def test_a_plan_keeps_its_limits_and_ends_upright_on_its_way_to_rest(params, track):
    """Within the force limit and the track less its margin; at the horizon the pole is
    up and nearly still, the cart slow and heading for the centre: the plan's terminal
    cost is the cost to go of the LQR that brings it to rest there."""
    planner = SwingUpPlanner(params, 10.0, 0.01, 0.001, track_limit=track)
    plan = planner.plan(STARTS)
    assert plan.forces.shape == (3, planner.periods)
    assert np.abs(plan.forces).max() <= 10.0
    room = track - PlanCost().track_margin
    assert np.abs(plan.states[:, :, 0]).max() < room
    end = plan.states[:, -1]
    assert np.abs(wrap_angle(end[:, 1])).max() < 0.05
    assert np.abs(end[:, 3]).max() < 0.1
    assert np.abs(end[:, [0, 2]]).max() < 0.5
    assert np.all((end[:, 0] * end[:, 2] < 0) | (np.abs(end[:, 0]) < 0.05))
    # up well inside the horizon: one pump, as a minimum-time swing-up
    assert np.all(plan.up_time < 0.7 * planner.horizon)
    # the plan is the model's own trajectory of its forces
    replay = planner.plan(STARTS[:1])
    np.testing.assert_allclose(replay.forces, plan.forces[:1], atol=1e-9)


def test_the_compiled_planner_makes_the_references_plans():
    """From the grid of first guesses (a start off rest) and from the plan from rest (a
    start near it), in one call."""
    planner = SwingUpPlanner(OURS, 10.0, 0.01, 0.001, track_limit=1.5, horizon=2.0, max_iter=30)
    starts = np.array([FAR, STARTS[1]])
    np.testing.assert_array_equal(planner.near_rest(starts), [False, True])
    compiled = planner.plan(starts)
    reference = planner.plan(starts, compiled=False)
    # the same plans; numpy's and numba's sin and cos may differ in their last bit
    np.testing.assert_allclose(compiled.cost, reference.cost, rtol=1e-9)
    np.testing.assert_allclose(compiled.forces, reference.forces, atol=1e-3)
    np.testing.assert_allclose(compiled.states, reference.states, atol=1e-4)
    scale = np.abs(reference.gains).max()
    np.testing.assert_allclose(compiled.gains, reference.gains, atol=1e-4 * scale)
    np.testing.assert_array_equal(compiled.up_time, reference.up_time)


def test_the_plan_is_tracked_up_in_the_plans_time_on_the_engine():
    """On MuJoCo, with the nominal model the planner holds, the tracked swing-up is up no
    later than the plan's own time + 5 % and succeeds; it is faster than the energy pump."""
    config = sc.load("cartpole-swingup", {"swingup_mode": "plan"})
    setup = sc.build(config, "swingup")
    planned = setup.controller.planner.plan(setup.spec.x0)
    m = sc.scenario_metrics(config, sc.run(config))
    assert m["success"]
    assert m["swingup_time_s"] <= 1.05 * planned.up_time[0]
    pump = sc.scenario_metrics(config, sc.run(config.with_overrides({"swingup_mode": "energy"})))
    assert m["swingup_time_s"] < pump["swingup_time_s"]


def test_a_planned_swingup_runs_batched_with_its_own_plan_per_run():
    config = sc.load("cartpole-swingup", {"plant": "twin", "swingup_mode": "plan"})
    batch = {"theta0": np.array([np.pi, np.pi - 0.2]), "true_pole_mass": np.array([0.1, 0.12])}
    result = sc.run(config, n=2, batch=batch)
    alone = sc.run(config.with_overrides({"theta0": np.pi - 0.2, "true_pole_mass": 0.12}))
    np.testing.assert_array_equal(result.applied[1], alone.applied[0])
    assert all(sc.scenario_metrics(config, result, i)["success"] for i in range(2))


def test_bad_planner_settings_are_refused_before_work():
    balance = sc.build(sc.load("cartpole-swingup"), "swingup").controller.balance
    with pytest.raises(ValueError, match="swingup_mode must be one of energy, plan"):
        SwingUpController(OURS, balance, 10.0, swingup_mode="optimal")
    with pytest.raises(ValueError, match="physics_step"):
        SwingUpController(OURS, balance, 10.0, swingup_mode="plan")
    with pytest.raises(ValueError, match="plan_departure"):
        SwingUpController(
            OURS, balance, 10.0, swingup_mode="plan", physics_step=0.001, plan_departure=0.0
        )
    with pytest.raises(ValueError, match="replan_every"):
        SwingUpController(
            OURS, balance, 10.0, swingup_mode="mpc", physics_step=0.001, replan_every=0
        )
    with pytest.raises(ValueError, match="plan_horizon is read only with swingup_mode plan or"):
        SwingUpController(OURS, balance, 10.0, plan_horizon=2.0)
    with pytest.raises(ValueError, match="replan_every is read only with swingup_mode mpc"):
        SwingUpController(
            OURS, balance, 10.0, swingup_mode="plan", physics_step=0.001, replan_every=2
        )
    with pytest.raises(ValueError, match="whole number of physics steps"):
        SwingUpController(OURS, balance, 10.0, swingup_mode="plan", physics_step=0.003)
    with pytest.raises(ValueError, match="plan horizon"):
        SwingUpPlanner(OURS, 10.0, 0.01, 0.001, horizon=0.0)
    with pytest.raises(ValueError, match="plan cost effort"):
        PlanCost(effort=0.0)
    with pytest.raises(ValueError, match=r"state must be \(n, 4\)"):
        SwingUpPlanner(OURS, 10.0, 0.01, 0.001).plan(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="swingup_mode must be one of"):
        sc.load("cartpole-swingup", {"swingup_mode": "optimal"})
    assert TRACK_MARGIN_M < PlanCost().track_margin


def test_the_period_maps_jacobian_is_its_derivative():
    """The closed-form Jacobian of a period (compiled and numpy alike) against central
    differences of the period map, on a damped model at random states and forces."""
    from smcsim.control import planning
    from smcsim.kernels import planning as kp

    q = np.array([[1.0, 0.1, 0.006, 0.3, 9.8, 0.01, 0.3]])
    rng = np.random.default_rng(0)
    states, forces = rng.normal(size=(1, 9, 4)), 5.0 * rng.normal(size=(1, 8))
    a, b = planning.jacobians(states, forces, q, 10, 0.001)
    ak, bk = np.empty((8, 4, 4)), np.empty((8, 4))
    kp.jacobians(states[0], forces[0], q[0], 10, 0.001, ak, bk)
    np.testing.assert_allclose(ak, a[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(bk, b[0], rtol=1e-12, atol=1e-14)
    eps, rows = 1e-6, np.repeat(q, 8, axis=0)
    for j in range(5):
        up, down = states[0, :8].copy(), states[0, :8].copy()
        fu, fd = forces[0].copy(), forces[0].copy()
        if j < 4:
            up[:, j] += eps
            down[:, j] -= eps
        else:
            fu += eps
            fd -= eps
        slope = (
            planning.period_step(up, fu, rows, 10, 0.001)
            - planning.period_step(down, fd, rows, 10, 0.001)
        ) / (2 * eps)
        np.testing.assert_allclose(slope, a[0, :, :, j] if j < 4 else b[0], atol=1e-8)


def test_the_compiled_replan_is_the_references():
    planner = SwingUpPlanner(OURS, 10.0, 0.01, 0.001, track_limit=1.5, horizon=2.0)
    plan = planner.plan(STARTS[1:])
    shifted = np.concatenate([plan.forces[:, 5:], np.zeros((2, 5))], axis=1)
    state = plan.states[:, 5] + np.array([0.01, -0.02, 0.0, 0.05])  # off the plan
    compiled = planner.replan(state, shifted, iterations=2)
    reference = planner.replan(state, shifted, iterations=2, compiled=False)
    np.testing.assert_allclose(compiled.cost, reference.cost, rtol=1e-9)
    np.testing.assert_allclose(compiled.forces, reference.forces, atol=1e-3)
    scale = np.abs(reference.gains).max()
    np.testing.assert_allclose(compiled.gains, reference.gains, atol=1e-4 * scale)
    # each iteration improves on the last from the state it is given
    assert np.all(compiled.cost <= planner.replan(state, shifted, iterations=1).cost)
    with pytest.raises(ValueError, match=r"forces must be \(n, 200\)"):
        planner.replan(state, shifted[:, :10])


def test_a_replans_line_search_starts_at_the_step_it_is_given():
    """From a state off the plan the full step overshoots: started at 1 the line search
    halves it, and the step it accepts is the plan's ``step``; started lower it accepts no
    larger step, and compiled and reference agree on it."""
    planner = SwingUpPlanner(OURS, 10.0, 0.01, 0.001, track_limit=1.5, horizon=2.0)
    plan = planner.plan(STARTS[1:])
    shifted = np.concatenate([plan.forces[:, 5:], np.zeros((2, 5))], axis=1)
    state = plan.states[:, 5] + np.array([0.05, -0.1, 0.1, 0.5])
    full = planner.replan(state, shifted)
    assert plan.step is None and np.all(full.step <= 1.0) and np.any(full.step < 1.0)
    first = np.array([0.25, 1.0 / 64])
    compiled = planner.replan(state, shifted, first_step=first)
    reference = planner.replan(state, shifted, compiled=False, first_step=first)
    np.testing.assert_array_equal(compiled.step, reference.step)
    np.testing.assert_allclose(compiled.cost, reference.cost, rtol=1e-9)
    assert np.all(compiled.step <= first)
    from smcsim.control.planning import rollout

    s0, q, c, terminal = planner._rows(state)
    _, _, warm = rollout(s0, shifted, q, c, planner.nsub, 0.001, terminal)
    assert np.all(compiled.cost < warm)  # the accepted step improves on the warm start
    for bad in (0.0, 1.5, np.nan):
        with pytest.raises(ValueError, match="first_step"):
            planner.replan(state, shifted, first_step=bad)


def test_the_fused_rollout_is_the_rollout_and_its_jacobians():
    """One pass for the states, the cost and the Jacobians gives :func:`rollout`'s states
    and cost to the bit, and :func:`jacobians`' matrices."""
    from smcsim.kernels import planning as kp

    planner = SwingUpPlanner(OURS, 10.0, 0.01, 0.001, track_limit=1.5, horizon=2.0)
    s0, q, c, terminal = planner._rows(STARTS[1:2])
    forces = 12.0 * np.sin(np.linspace(0.0, 20.0, planner.periods))  # clipped to 10 N
    n = planner.periods
    us, traj = forces.copy(), np.zeros((n + 1, 4))
    cost = kp.rollout(s0[0], us, q[0], c[0], planner.nsub, 0.001, terminal[0], traj)
    a, b = np.empty((n, 4, 4)), np.empty((n, 4))
    kp.jacobians(traj, us, q[0], planner.nsub, 0.001, a, b)
    fused_us, fused = forces.copy(), np.zeros((n + 1, 4))
    fa, fb = np.empty((n, 4, 4)), np.empty((n, 4))
    args = (q[0], c[0], planner.nsub, 0.001, terminal[0], fused, fa, fb)
    assert kp.rollout(s0[0], fused_us, *args) == cost
    np.testing.assert_array_equal(fused, traj)
    np.testing.assert_array_equal(fused_us, us)
    np.testing.assert_array_equal(fa, a)
    np.testing.assert_array_equal(fb, b)
    # a first guess's cost: the rollout's, or inf once it reaches the bound
    guess = (s0[0], forces.copy(), q[0], c[0], planner.nsub, 0.001, terminal[0])
    assert kp.guess_cost(*guess, np.inf) == cost
    assert kp.guess_cost(*guess, np.nextafter(cost, np.inf)) == cost
    assert kp.guess_cost(*guess, cost) == np.inf
    assert kp.guess_cost(*guess, 0.5 * cost) == np.inf


def test_replanning_or_the_pump_succeeds_where_the_plan_alone_fails():
    """Poles 40 to 70 % heavier than the controller's model: tracking the plan made at
    the start, and nothing else, leaves the track on each; replanning from the measured
    state swings up at least three of the four (one iteration a period is not reliable:
    on one of them it catches the pole with the cart running and leaves the track), and
    the plan that hands over to the energy pump once the pole leaves it by more than
    plan_departure swings up all four."""
    batch = {"true_pole_mass": np.array([0.14, 0.15, 0.16, 0.17])}
    alone = sc.load(
        "cartpole-swingup", {"plant": "twin", "swingup_mode": "plan", "plan_departure": inf}
    )
    mpc = sc.load(
        "cartpole-swingup", {"plant": "twin", "swingup_mode": "mpc", "plan_departure": inf}
    )
    handed = sc.load("cartpole-swingup", {"plant": "twin", "swingup_mode": "plan"})

    def outcomes(config):
        result = sc.run(config, "swingup", n=4, batch=batch)
        return result, [sc.scenario_metrics(config, result, i)["success"] for i in range(4)]

    planned, planned_ok = outcomes(alone)
    assert not any(planned_ok)
    assert all(status.value == "left_track" for status in planned.status)
    assert sum(outcomes(mpc)[1]) >= 3
    pumped, pumped_ok = outcomes(handed)
    assert all(pumped_ok)
    # each tracked the plan first and pumped after (the pump's force is not the plan's)
    np.testing.assert_array_equal(pumped.applied[:, :5], planned.applied[:, :5])
    assert all(np.any(pumped.applied[i] != planned.applied[i]) for i in range(4))


@pytest.mark.parametrize(("params", "track"), [(OURS, 1.5), (LONG, 1.8)], ids=["ours", "long"])
def test_a_plan_near_rest_from_the_plan_made_there_is_as_cheap_as_the_grids(params, track):
    """From perturbed hanging starts within WARM_BAND (the foreign models' perturbation,
    hanging_state's), iLQR from the plan from rest and its mirror finds a plan no dearer
    than the full grid of first guesses, up as soon, within the limits; with no band
    every start is planned from the grid."""
    planner = SwingUpPlanner(params, 10.0, 0.01, 0.001, track_limit=track)
    grid = SwingUpPlanner(params, 10.0, 0.01, 0.001, track_limit=track, warm_band=None)
    rng = np.random.default_rng(3)
    starts = REST + rng.normal(0.0, [0.05, 0.05, 0.05, 0.1], (40, 4))
    starts = starts[planner.near_rest(starts)][:6]
    assert starts.shape[0] == 6 and not grid.near_rest(starts).any()
    warm, full = planner.plan(starts), grid.plan(starts)
    assert np.all(warm.cost <= full.cost * (1.0 + 1e-6))
    assert np.all(warm.up_time <= full.up_time + planner.control_period)
    assert np.abs(warm.forces).max() <= 10.0
    assert np.abs(warm.states[:, :, 0]).max() < track - PlanCost().track_margin
    # both mirror images are tried: a start to one side is planned by a push to the other
    mirrored = planner.plan(np.array([[0.05, np.pi + 0.05, 0.0, 0.0], [-0.05, np.pi - 0.05, 0, 0]]))
    assert mirrored.forces[0, 0] == -mirrored.forces[1, 0] != 0.0
    # the band is a box about hanging, theta wrapped: -pi is pi
    edge = np.array([WARM_BAND[0], -np.pi + WARM_BAND[1], -WARM_BAND[2], WARM_BAND[3]])
    assert planner.near_rest(np.array([edge, 1.01 * edge])).tolist() == [True, False]


def test_bad_warm_bands_are_refused():
    with pytest.raises(ValueError, match=r"plan warm_band must be 4 values"):
        SwingUpPlanner(OURS, 10.0, 0.01, 0.001, warm_band=(0.1, 0.1))
    with pytest.raises(ValueError, match="plan warm_band"):
        SwingUpPlanner(OURS, 10.0, 0.01, 0.001, warm_band=(0.1, -0.1, 0.1, 0.1))


@pytest.mark.parametrize("departure", [0.3, inf], ids=["pumps", "never-pumps"])
def test_a_run_released_from_a_capture_pumps_or_plans_afresh(departure, monkeypatch):
    """Released from a capture (the pole past release_angle): with a finite
    plan_departure the pump takes the run over and no plan is made; with
    plan_departure=inf (the pump never does) a new plan is made from the measured state."""
    from smcsim.control.swingup import CAPTURE, PUMPING, SWING

    balance = sc.build(sc.load("cartpole-swingup"), "swingup").controller.balance
    law = SwingUpController(
        OURS,
        balance,
        10.0,
        track_limit=1.5,
        swingup_mode="plan",
        physics_step=0.001,
        plan_departure=departure,
    )
    planned = []
    plan = SwingUpPlanner.plan
    monkeypatch.setattr(
        SwingUpPlanner, "plan", lambda self, s, *a, **k: planned.append(s) or plan(self, s, *a, **k)
    )
    state = law.init(2)
    state = state._replace(mode=np.array([CAPTURE, SWING], dtype=state.mode.dtype))
    z = np.array([[0.2, 1.2, 0.5, -2.0], [0.0, np.pi, 0.0, 0.0]])  # falling; hanging
    out, after = law.step(state, 0.0, z[:, 1], z[:, 3], (0.0, 0.0, 0.0), z)
    assert np.all(out.mode == SWING)
    if np.isfinite(departure):
        assert after.plan_step.tolist() == [PUMPING, 1]
        assert len(planned) == 1 and planned[0].shape[0] == 1  # the hanging run's plan
    else:
        assert after.plan_step.tolist() == [1, 1]
        assert sum(s.shape[0] for s in planned) == 2
