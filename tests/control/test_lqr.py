"""The LQR baselines: the gain against a Riccati equation solved independently, the
closed loop it designs, and the law on every plant, in the swing-up and the tuner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.control.lqr import CartPoleLQR, LinearisingLQR, zero_order_hold
from smcsim.plants.cartpole import CartPoleParams, upright_linearisation
from smcsim.plants.vdp import VanDerPolNominal
from smcsim.sim.engine import simulate


def _hold_by_series(a: np.ndarray, b: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)`` from the power series of ``exp(A T)`` and its integral (no scipy)."""
    n = a.shape[0]
    ad, bd, term = np.eye(n), np.zeros_like(b), np.eye(n)
    for k in range(1, 40):
        bd = bd + term @ b * period / k  # term = (A T)^(k-1) / (k-1)!
        term = term @ a * period / k
        ad = ad + term
    return ad, bd


def _gain_by_iteration(a, b, q, r, period) -> np.ndarray:
    """The DARE's gain of ``z' = A z + B u`` held over ``period``, by iteration."""
    return _discrete_gain_by_iteration(*_hold_by_series(a, b, period), q, r)


def _discrete_gain_by_iteration(ad, bd, q, r) -> np.ndarray:
    """The DARE's gain from iterating the Riccati difference equation to convergence."""
    p = q.copy()
    for _ in range(200_000):
        k = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
        new = q + ad.T @ p @ (ad - bd @ k)
        if np.max(np.abs(new - p)) <= 1e-12 * np.max(np.abs(new)):
            break
        p = new
    return np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)


def test_the_cartpole_gain_solves_the_riccati_equation_found_by_iteration():
    params = CartPoleParams()
    lqr = CartPoleLQR(params, 0.01, (3.0, 300.0, 10.0, 3.0), 0.1)
    a, b = upright_linearisation(
        params.cart_mass, params.pole_mass, params.pole_com, params.hinge_inertia, params.gravity
    )
    expected = _gain_by_iteration(a, b, np.diag([3.0, 300.0, 10.0, 3.0]), np.array([[0.1]]), 0.01)
    np.testing.assert_allclose(lqr.gain, expected[0], rtol=1e-6)
    ad, bd = zero_order_hold(a, b, 0.01)
    poles = np.linalg.eigvals(ad - bd @ lqr.gain[None, :])
    assert np.max(np.abs(poles)) < 1.0  # the sampled loop it designs is stable


def test_the_error_chain_gain_solves_the_riccati_equation_and_holds_in_closed_form():
    """The chain of integrators (int e, e, e') held over T is known exactly:
    Ad = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]], Bd = [T^3/6, T^2/2, T]."""
    period = 0.01
    law = LinearisingLQR(VanDerPolNominal(), period, (1e4, 1e4, 10.0), 1e-3)
    a = np.diag(np.ones(2), 1)
    b = np.array([[0.0], [0.0], [1.0]])
    ad, bd = zero_order_hold(a, b, period)
    t = period
    np.testing.assert_allclose(ad, [[1, t, t * t / 2], [0, 1, t], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(bd[:, 0], [t**3 / 6, t * t / 2, t], rtol=1e-12)
    expected = _gain_by_iteration(a, b, np.diag([1e4, 1e4, 10.0]), np.array([[1e-3]]), period)
    np.testing.assert_allclose(law.gains, expected[0], rtol=1e-6)


def test_the_cart_integral_gain_solves_the_augmented_riccati_equation():
    """With ``lqr_q_x_int`` the design is the sampled cart-pole augmented with the cart's
    integral as the controller integrates it, ``xi[k+1] = xi[k] + T x[k]``."""
    params, period = CartPoleParams(), 0.01
    lqr = CartPoleLQR(params, period, (100.0, 400.0, 4.0, 1.0), 0.01, integral_weight=100.0)
    a, b = upright_linearisation(
        params.cart_mass, params.pole_mass, params.pole_com, params.hinge_inertia, params.gravity
    )
    ad4, bd4 = _hold_by_series(a, b, period)
    ad = np.zeros((5, 5))
    ad[:4, :4], ad[4, 0], ad[4, 4] = ad4, period, 1.0
    bd = np.vstack([bd4, [[0.0]]])
    q = np.diag([100.0, 400.0, 4.0, 1.0, 100.0])
    expected = _discrete_gain_by_iteration(ad, bd, q, np.array([[0.01]]))[0]
    np.testing.assert_allclose([*lqr.gain, lqr.integral_gain], expected, rtol=1e-6)
    assert np.max(np.abs(np.linalg.eigvals(ad - bd @ expected[None, :]))) < 1.0
    without = CartPoleLQR(params, period, (100.0, 400.0, 4.0, 1.0), 0.01)
    assert without.integral_gain == 0.0


def test_the_cart_integral_brings_the_cart_home_against_a_steady_push():
    """A steady 1 N on the cart: without the integral the cart settles where the LQR's
    cart spring balances it; with it, at the centre."""
    final = {}
    for q_int in (0.0, 100.0):
        config = sc.load(
            "cartpole-balance",
            {
                "dist": "step",
                "dist_amp": 1.0,
                "dist_time": 0.0,
                "dist_channel": "cart",
                "lqr_q_x_int": q_int,
                "duration": 15.0,
            },
        )
        result = sc.run(config, "lqr")
        assert result.status[0].value == "ok"
        final[q_int] = abs(result.state_of("cart_position_m")[0, -1])
    assert final[0.0] > 0.1 and final[100.0] < 1e-3


def test_per_run_weights_give_per_run_gains():
    params = CartPoleParams()
    lqr = CartPoleLQR(params, 0.01, (3.0, np.array([300.0, 30.0]), 10.0, 3.0), 0.1)
    one = CartPoleLQR(params, 0.01, (3.0, 30.0, 10.0, 3.0), 0.1)
    assert lqr.gain.shape == (2, 4)
    np.testing.assert_allclose(lqr.gain[1], one.gain, rtol=1e-12)
    with pytest.raises(ValueError, match="lqr weights"):
        CartPoleLQR(params, 0.01, (3.0, -1.0, 10.0, 3.0), 0.1)


def test_on_its_own_model_the_linearised_error_follows_the_designed_loop():
    """Van der Pol with model = plant, no disturbance, y_r = 0: the command cancels f and
    g at each period's start, so the sampled error follows the designed discrete loop
    xi[k+1] = (Ad - Bd K) xi[k] up to f's change within the period: within 1 % of the
    initial error over the first 3 s."""
    # weights slow enough that the oscillator's own f (unstable at the origin) matters
    weights = {"lqr_q_int": 1.0, "lqr_q_e": 1.0, "lqr_q_e_dot": 1.0, "lqr_r": 1.0}
    config = sc.load(
        "vdp-track",
        {"ref_amp": 0.0, "dist": "none", "x10": 0.05, "x20": 0.0, "duration": 3.0, **weights},
    )
    setup = sc.build(config, "lqr")
    law = setup.controller
    for compiled in (True, False):
        _follows(simulate(setup.spec, law, compiled=compiled), law)


def _follows(result, law) -> None:
    ad, bd = zero_order_hold(np.diag(np.ones(2), 1), np.array([[0.0], [0.0], [1.0]]), 0.01)
    closed = ad - bd @ np.array([law.gains])
    xi = np.array([0.0, -0.05, 0.0])
    for k in range(1, 300):
        xi = closed @ xi
        assert result.error[0, k] == pytest.approx(xi[1], abs=0.01 * 0.05)


@pytest.mark.parametrize("name", ["vdp-track", "tank-leak"])
def test_lqr_is_a_strong_baseline_on_the_analytic_plants(name):
    config = sc.load(name)
    result = sc.run(config, "lqr")
    metrics = sc.scenario_metrics(config, result)
    assert metrics["success"], metrics


def test_lqr_balances_the_cartpole_and_brings_the_cart_home():
    config = sc.load("cartpole-balance", {"dist": "none"})
    result = sc.run(config, "lqr")
    metrics = sc.scenario_metrics(config, result)
    assert metrics["success"]
    assert abs(result.state_of("cart_position_m")[0, -1]) < 0.01
    assert metrics["final_error_ptp"] < 5e-4 and metrics["final_mean_abs_u"] < 0.01


def test_the_swingup_keeps_the_lqr_after_capture_quietly():
    config = sc.load("cartpole-swingup", {"balance_law": "lqr"})
    metrics = sc.scenario_metrics(config, sc.run(config))
    assert metrics["success"] and metrics["swingup_time_s"] < 2.2
    assert metrics["final_mean_abs_u"] < 0.01 * config["force_limit"]
    assert metrics["final_error_ptp"] < 0.005


def test_lqr_weights_are_scenario_parameters_with_ranges():
    with pytest.raises(ValueError, match="lqr_r"):
        sc.load("cartpole-balance", {"lqr_r": 0.0})
    with pytest.raises(ValueError, match="lqr_q_theta"):
        sc.load("cartpole-balance", {"lqr_q_theta": -1.0})
    assert "lqr_q_e_dot" not in sc.load("tank-leak").values  # relative degree 1: no e'
    assert math.isfinite(sc.load("vdp-track")["lqr_q_e_dot"])


def test_lqr_is_tuned_over_its_own_weights():
    from smcsim.tuning.problem import default_params

    assert default_params("lqr", sc.load("tank-leak")) == ("lqr_q_int", "lqr_q_e", "lqr_r")
    assert default_params("lqr", sc.load("cartpole-balance"))[:2] == ("lqr_q_x", "lqr_q_theta")


@pytest.mark.parametrize("name", ["long-geared-rk4", "flipped-hinge", "hanging-at-zero-damped"])
def test_make_policy_builds_the_lqr_for_any_mujoco_cartpole(name):
    """On each foreign model, from 0.1 rad off upright: the pole held within 0.005 rad and
    the cart brought back within 0.1 m over the last 2 s of 10 s."""
    from smcsim.adapters.policy import make_policy, run_policy
    from smcsim.models.foreign import NAMES, foreign_models
    from smcsim.plants.cartpole import wrap_angle
    from smcsim.plants.mjcf import read_cartpole

    model = foreign_models()[name]
    geometry = read_cartpole(model, **NAMES)
    policy = make_policy(model, "lqr", control_period=0.01, **NAMES)
    qpos = np.zeros(model.nq)
    qpos[geometry.hinge_qpos] = (0.1 - geometry.angle_offset) / geometry.angle_sign
    out = run_policy(model, policy, duration=10.0, qpos0=qpos)
    last = out["time"] >= out["time"][-1] - 2.0
    assert np.max(np.abs(wrap_angle(out["state"][last, 1]))) < 0.005
    assert np.max(np.abs(out["state"][last, 0])) < 0.1


def test_each_distinct_design_is_solved_once(monkeypatch):
    """A robust tuning's point runs its weights on several plants: the error chain's design
    does not read the plant, so 8 runs of 2 weight sets solve 2 Riccati equations, and the
    same sets designed again solve none."""
    from smcsim.control import lqr

    solved = []
    solve = lqr.discrete_lqr

    def counting(*args):
        solved.append(1)
        return solve(*args)

    monkeypatch.setattr(lqr, "discrete_lqr", counting)
    monkeypatch.setattr(lqr, "_DESIGNED", {})
    q_e = np.array([1e4, 2e4] * 4)
    law = LinearisingLQR(VanDerPolNominal(), 0.01, (1e4, q_e, 10.0), 1e-3)
    assert len(solved) == 2
    one = LinearisingLQR(VanDerPolNominal(), 0.01, (1e4, 2e4, 10.0), 1e-3)
    assert len(solved) == 2  # designed before
    np.testing.assert_array_equal(law.gains[1][1::2], one.gains[1])
    params = CartPoleParams(pole_mass=np.array([0.1, 0.1, 0.12]))
    CartPoleLQR(params, 0.01, (3.0, 300.0, 10.0, 3.0), 0.1)
    assert len(solved) == 4  # two distinct models


def _dare_residual(a, b, q, r, x) -> float:
    k = np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a)
    return float(np.abs(a.T @ x @ a - a.T @ x @ b @ k + q - x).max() / np.abs(x).max())


def test_the_compiled_riccati_solver_is_scipys_on_random_systems():
    """The doubling (smcsim.kernels.riccati.dare) against its reference,
    scipy.linalg.solve_discrete_are, on 200 random pairs of 2 to 5 states: the same
    solution to 1e-8 and a residual as small as scipy's or smaller."""
    import scipy.linalg

    from smcsim.control.lqr import DARE_MAX_ITER, DARE_TOL
    from smcsim.kernels.riccati import dare

    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(200):
        n = int(rng.integers(2, 6))
        a = rng.normal(size=(n, n)) * 0.6
        b = rng.normal(size=(n, 1))
        q = np.diag(rng.uniform(1e-4, 10.0, n))
        r = np.array([[10.0 ** rng.uniform(-4, 2)]])
        reference = scipy.linalg.solve_discrete_are(a, b, q, r)
        x, converged = dare(a, b, q, r, DARE_TOL, DARE_MAX_ITER)
        assert converged
        np.testing.assert_allclose(x, reference, rtol=0, atol=1e-8 * np.abs(reference).max())
        ours, theirs = (_dare_residual(a, b, q, r, m) for m in (x, reference))
        assert ours <= max(theirs, 1e-12)
        checked += 1
    assert checked == 200


def test_the_riccati_solver_falls_back_to_scipy_where_doubling_cannot_converge():
    """An unstable mode the input cannot reach has no stabilising solution: the doubling
    says it did not converge, and solve_dare gives scipy's answer (its error)."""
    import scipy.linalg

    from smcsim.control.lqr import solve_dare
    from smcsim.kernels.riccati import dare

    a = np.diag([1.5, 0.5])
    b = np.array([[0.0], [1.0]])
    q, r = np.eye(2), np.eye(1)
    _, converged = dare(a, b, q, r, 1e-12, 100)
    assert not converged
    with pytest.raises((ValueError, np.linalg.LinAlgError)) as ours:
        solve_dare(a, b, q, r)
    with pytest.raises((ValueError, np.linalg.LinAlgError)) as theirs:
        scipy.linalg.solve_discrete_are(a, b, q, r)
    assert type(ours.value) is type(theirs.value)
