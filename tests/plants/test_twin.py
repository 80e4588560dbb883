"""The analytic twin of the MJCF cart-pole against MuJoCo: the same trajectories on the
nominal plant, on each varied parameter, with the joints' friction, through every
disturbance channel and under the swing-up's modes; its whole loop compiled; and what it
does not model, refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.plants.twin import CartPoleTwin
from smcsim.sim.engine import simulate

TOL = 1e-6  # rad, over the whole run


def _both(name: str, overrides: dict, controller: str, n: int = 1, batch=None):
    """The same closed loop on MuJoCo and on the scenario's twin (``plant=twin``)."""
    engine = sc.run(sc.load(name, overrides), controller, n=n, batch=batch)
    twin = sc.run(sc.load(name, {**overrides, "plant": "twin"}), controller, n=n, batch=batch)
    return engine, twin


def _close(a, b, tol: float = TOL) -> float:
    assert a.status == b.status
    np.testing.assert_array_equal(a.valid_samples, b.valid_samples)
    n = int(a.valid_samples.min())
    gap = float(np.abs(a.state[:, :n, 1] - b.state[:, :n, 1]).max())
    assert gap < tol, gap
    return gap


def test_the_papers_balance_on_the_twin_is_mujocos():
    """Pole channel d = 10 sin t, PID-SMC, 10 s: theta within 1e-6 rad of MuJoCo; the twin's
    run is the compiled whole loop (no track, no delay)."""
    engine, twin = _both("cartpole-balance", {}, "pid-smc")
    _close(engine, twin)
    config = sc.load("cartpole-balance", {"plant": "twin"})
    setup = sc.build(config, "pid-smc")
    assert isinstance(setup.spec.plant, CartPoleTwin)
    python = simulate(setup.spec, setup.controller, compiled=False)  # the per-period loop
    np.testing.assert_allclose(python.state, twin.state, rtol=0, atol=1e-12)


def test_each_varied_parameter_moves_the_twin_as_it_moves_mujoco():
    """One run per parameter pushed off the nominal, in one batch: the true masses,
    inertia, centre of mass, hinge and slider damping, the motor's gain."""
    batch = {
        "true_cart_mass": np.array([1.4, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
        "true_pole_mass": np.array([0.1, 0.14, 0.1, 0.1, 0.1, 0.1, 0.1]),
        "true_pole_inertia": np.array([0.006, 0.006, 0.009, 0.006, 0.006, 0.006, 0.006]),
        "true_pole_com": np.array([0.3, 0.3, 0.3, 0.36, 0.3, 0.3, 0.3]),
        "true_hinge_damping": np.array([0.0, 0.0, 0.0, 0.0, 0.02, 0.0, 0.0]),
        "true_slider_damping": np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0]),
        "true_motor_gain": np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.8]),
    }
    engine, twin = _both("cartpole-balance", {}, "pid-smc", n=7, batch=batch)
    _close(engine, twin)
    nominal = sc.run(sc.load("cartpole-balance", {"plant": "twin"}), "pid-smc")
    for i in range(7):  # each run differs from the nominal one: the parameter acted
        assert np.abs(twin.state[i, :, 1] - nominal.state[0, :, 1]).max() > 1e-4, i


@pytest.mark.parametrize("channel", ["pole", "cart", "tip"])
def test_every_disturbance_channel_enters_the_twin_as_it_enters_mujoco(channel):
    amp = {"pole": 10.0, "cart": 2.0, "tip": 1.0}[channel]
    overrides = {"dist_channel": channel, "dist_amp": amp, "true_pole_mass": 0.12}
    engine, twin = _both("cartpole-balance", overrides, "pid-smc")
    _close(engine, twin)


def test_the_swing_up_switches_modes_in_the_same_periods():
    """The rig from 0.2 rad and a swing-up from hanging, through the Python loop (the
    swing-up controller is not compiled): the same mode in every period."""
    for name in ("cartpole-balance-rig", "cartpole-swingup"):
        engine, twin = _both(name, {}, "swingup")
        _close(engine, twin)
        np.testing.assert_array_equal(engine.mode, twin.mode)
    assert len(set(engine.mode[0].tolist())) == 3  # swing-up, capture, balance all ran


MISMATCHED = {
    "true_pole_mass": 0.07,
    "true_cart_mass": 1.4,
    "true_pole_com": 0.34,
    "true_pole_inertia": 0.008,
}


@pytest.mark.parametrize(
    "friction",
    [{"true_slider_friction": 0.8}, {"true_hinge_friction": 0.003}],
    ids=["slider", "hinge"],
)
def test_joint_friction_is_mujocos_soft_constraint(friction):
    """Coulomb friction on one joint, on a mismatched plant, through a swing-up from hanging
    and the rig's balance: the same trajectory to rounding (a hard-constraint friction
    differs here by centimetres)."""
    for name in ("cartpole-swingup", "cartpole-balance-rig"):
        engine, twin = _both(name, {**MISMATCHED, **friction}, "swingup")
        _close(engine, twin, tol=1e-9)
        np.testing.assert_array_equal(engine.mode, twin.mode)


def test_friction_on_both_joints_differs_by_mujocos_solver_tolerance(monkeypatch):
    """With both joints' friction the two constraints couple, and MuJoCo's PGS stops at its
    tolerance (1e-8) where the twin's sweeps converge: the trajectories part by micro-
    radians over 10 s; with MuJoCo's tolerance at 0 they agree to rounding again."""
    from smcsim.plants import mjcf

    both = {**MISMATCHED, "true_slider_friction": 0.8, "true_hinge_friction": 0.003}
    engine, twin = _both("cartpole-swingup", both, "swingup")
    gap = _close(engine, twin, tol=1e-4)
    assert gap > 1e-9  # it is a difference, and not the single-joint case's rounding
    np.testing.assert_array_equal(engine.mode, twin.mode)
    build = mjcf.build_model

    def converged(**kwargs):
        model = build(**kwargs)
        model.opt.tolerance, model.opt.iterations = 0.0, 1000
        return model

    monkeypatch.setattr(mjcf, "build_model", converged)
    exact = sc.run(sc.load("cartpole-swingup", both), "swingup")
    _close(exact, twin, tol=1e-9)


def test_the_kernels_friction_constants_are_the_stated_soft_constraint():
    from smcsim.kernels import cartpole
    from smcsim.plants.twin import FRICTION_SOLIMP, FRICTION_SOLREF

    impedance, dmax = FRICTION_SOLIMP
    assert cartpole.FRICTION_SOFT == pytest.approx((1 - impedance) / impedance)
    assert cartpole.FRICTION_B == pytest.approx(2 / (dmax * FRICTION_SOLREF[0]))


def _sweeps(p, f_slider, f_hinge, x_dot, theta_dot, m12, sweeps):
    """The friction forces after exactly ``sweeps`` projected Gauss-Seidel sweeps: the
    kernel's arithmetic with no early exit."""
    from smcsim.kernels import cartpole as k

    cart, pole, inertia, com = p[k.CP_CART], p[k.CP_POLE], p[k.CP_INERTIA], p[k.CP_COM]
    m11, m22 = cart + pole, inertia + pole * com * com
    det = m11 * m22 - m12 * m12
    i11, i22, i12 = m22 / det, m11 / det, -m12 / det
    det0 = m11 * m22 - (pole * com) ** 2
    r_x, r_t = k.FRICTION_SOFT * m22 / det0, k.FRICTION_SOFT * m11 / det0
    e_x = i11 * f_slider + i12 * f_hinge + k.FRICTION_B * x_dot
    e_t = i12 * f_slider + i22 * f_hinge + k.FRICTION_B * theta_dot
    mu_x, mu_t = p[k.CPP_SLIDER_FRICTION], p[k.CPP_HINGE_FRICTION]
    lx = lt = 0.0
    for _ in range(sweeps):
        if mu_x > 0.0:
            lx = min(max(lx - (e_x + (i11 + r_x) * lx + i12 * lt) / (i11 + r_x), -mu_x), mu_x)
        if mu_t > 0.0:
            lt = min(max(lt - (e_t + i12 * lx + (i22 + r_t) * lt) / (i22 + r_t), -mu_t), mu_t)
    return lx, lt


@pytest.mark.parametrize("joints", [(0.3, 0.0), (0.0, 0.02), (0.3, 0.02)])
def test_the_friction_solve_stops_at_its_fixed_point_with_the_full_solves_forces(joints):
    from smcsim import kernels
    from smcsim.kernels import cartpole as k

    rng = np.random.default_rng(7)
    p = np.zeros((len(kernels.PLANT_COLUMNS[kernels.CARTPOLE]), 1))
    p[[k.CP_CART, k.CP_POLE, k.CP_INERTIA, k.CP_COM], 0] = (1.0, 0.1, 0.006, 0.3)
    p[k.CPP_SLIDER_FRICTION, 0], p[k.CPP_HINGE_FRICTION, 0] = joints
    for _ in range(200):
        fs, fh, xd, td, theta = rng.normal(size=5) * (2.0, 0.2, 0.05, 0.5, 1.0)
        m12 = 0.1 * 0.3 * np.cos(theta)
        got = k._friction(p, 0, fs, fh, xd, td, m12)
        assert got == _sweeps(p[:, 0], fs, fh, xd, td, m12, k.FRICTION_SWEEPS)


def test_a_model_with_other_friction_constraints_is_refused():
    from smcsim.plants.mjcf import build_spec

    spec = build_spec(track_limit=1.5, force_limit=10.0)
    spec.joint("slider").solref_friction = [0.05, 1.0]
    with pytest.raises(ValueError, match="default soft constraint"):
        CartPoleTwin.from_model(spec.compile())


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"integrator": "RK4"}, "use integrator=Euler"),
        ({"plant": "bullet"}, "plant must be one of mujoco, twin"),
    ],
)
def test_what_the_twin_does_not_model_is_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        sc.run(sc.load("cartpole-balance", {"plant": "twin", **overrides}), "pid-smc")


def test_the_twin_checks_its_own_fields():
    with pytest.raises(ValueError, match="motor_gain"):
        CartPoleTwin(motor_gain=0.0)
    with pytest.raises(ValueError, match="dist_channel"):
        CartPoleTwin(channel="side")
    assert dataclasses.replace(CartPoleTwin(), channel="cart").channel == "cart"


def test_runs_that_end_early_leave_the_others_their_own_plants():
    """A batch with per-run friction, damping and motor gain where one run leaves the track
    (it starts at 1.3 m heading out at 2 m/s) and the others go on: each on the twin as on
    MuJoCo."""
    batch = {
        "x0": np.array([0.0, 1.3, 0.0]),
        "x_dot0": np.array([0.0, 2.0, 0.0]),
        "true_slider_friction": np.array([0.2, 0.3, 0.5]),
        "true_slider_damping": np.array([0.0, 0.5, 1.0]),
        "true_motor_gain": np.array([1.0, 0.9, 1.1]),
    }
    overrides = {"dist_amp": 4.0}
    engine, twin = _both("cartpole-balance-rig", overrides, "swingup", n=3, batch=batch)
    assert twin.valid_samples.min() < twin.valid_samples.max()  # one ended early
    _close(engine, twin, tol=1e-9)


def test_a_delay_that_splits_the_period_keeps_the_channel_of_its_start():
    """A delay of 5 physics steps: the command changes within each period, and the pole
    channel's torque is still the one of the period's start, as the MuJoCo plant takes it
    (taken at each sub-step instead, theta parts by 1e-4 rad over the paper's balance)."""
    engine, twin = _both("cartpole-balance", {"delay_steps": 5}, "pid-smc")
    _close(engine, twin, tol=1e-9)
