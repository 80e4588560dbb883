"""The shipped MJCF and the analytic cart-pole model agree; the model ships as package data."""

import functools
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from helpers import ROOT

from smcsim.models import model_path
from smcsim.plants.cartpole import CartPoleNominal, CartPoleParams, pole_torque_for_theta_accel
from smcsim.plants.mjcf import build_model

REPO = ROOT


def test_nominal_model_matches_mujoco_qacc_at_random_states():
    model = build_model()
    data = mujoco.MjData(model)
    nominal = CartPoleNominal()
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(500):
        theta = rng.uniform(-np.pi, np.pi)
        data.qpos[:] = [rng.uniform(-2, 2), theta]
        data.qvel[:] = rng.uniform(-8, 8, 2)
        force = rng.uniform(-50, 50)
        data.ctrl[:] = force
        mujoco.mj_forward(model, data)
        x_acc, theta_acc = nominal.accelerations(theta, data.qvel[1], force)
        worst = max(worst, abs(x_acc - data.qacc[0]), abs(theta_acc - data.qacc[1]))
    assert worst < 1e-10


def test_model_has_table_1_parameters():
    model = mujoco.MjModel.from_xml_path(str(model_path()))
    assert model.body("cart").mass[0] == pytest.approx(1.0)
    assert model.body("pole").mass[0] == pytest.approx(0.1)
    np.testing.assert_allclose(model.body("pole").inertia, 0.006)
    np.testing.assert_allclose(model.body("pole").ipos, [0, 0, 0.3])
    assert model.opt.gravity[2] == pytest.approx(-9.8)
    assert model.opt.timestep == pytest.approx(0.001)
    assert not model.jnt_limited.any() and not model.actuator_ctrllimited.any()


def test_pole_channel_torque_adds_exactly_d_to_theta_acceleration():
    model = build_model()
    data = mujoco.MjData(model)
    params = CartPoleParams()
    for theta in (0.0, 0.4, -1.2, 2.5):
        data.qpos[:] = [0.0, theta]
        data.qvel[:] = [0.3, -1.0]
        mujoco.mj_forward(model, data)
        base = data.qacc[1]
        data.qfrc_applied[1] = pole_torque_for_theta_accel(params, np.array(theta), np.array(7.0))
        mujoco.mj_forward(model, data)
        assert data.qacc[1] - base == pytest.approx(7.0, abs=1e-9)
        data.qfrc_applied[:] = 0


def test_limits_are_applied_to_the_compiled_model():
    model = build_model(track_limit=1.5, force_limit=10.0, physics_step=0.002)
    slider = model.joint("slider")
    assert model.jnt_limited[slider.id]
    np.testing.assert_allclose(model.jnt_range[slider.id], [-1.5, 1.5])
    np.testing.assert_allclose(model.actuator_ctrlrange[0], [-10, 10])
    assert model.opt.timestep == pytest.approx(0.002)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"track_limit": 0.0}, "track_limit"),
        ({"force_limit": -1.0}, "force_limit"),
        ({"physics_step": 0.0}, "physics_step"),
        ({"integrator": "leapfrog"}, "integrator"),
    ],
)
def test_bad_model_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        build_model(**kwargs)


def test_bad_physical_parameters_name_the_field():
    with pytest.raises(ValueError, match="pole_mass"):
        CartPoleParams(pole_mass=0.0)
    with pytest.raises(ValueError, match="pole_inertia"):
        CartPoleParams(pole_inertia=-1.0)


def test_model_ships_as_package_data(tmp_path):
    """A plain (non-editable) install, used from outside the checkout, finds the MJCF."""
    target = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(REPO),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    code = (
        "import smcsim.models as m, mujoco; p = m.model_path(); "
        "mujoco.MjModel.from_xml_path(str(p)); print(p)"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    path = Path(out.stdout.strip())
    assert path.is_file() and target in path.parents


def test_cart_and_tip_channels_are_the_forces_they_name():
    """The engine's generalised forces equal a cart force and a tip force applied in MuJoCo."""
    from smcsim.plants.mujoco_cartpole import MujocoCartPole

    model = build_model()
    theta = 0.4
    for channel in ("cart", "tip"):
        stepper = MujocoCartPole(model, channel=channel).start(
            np.array([[0.0, theta, 0, 0]]), 0.001
        )
        x = stepper.state()
        stepper.advance(None, x, np.zeros(1), np.full((1, 1), 3.0), 0)
        ours = stepper.state()[0]
        data = mujoco.MjData(model)
        data.qpos[:] = [0.0, theta]
        mujoco.mj_forward(model, data)
        if channel == "cart":
            point, body = data.xpos[model.body("cart").id], model.body("cart").id
        else:
            point, body = data.site_xpos[model.site("tip").id], model.body("pole").id
        mujoco.mj_applyFT(
            model, data, np.array([3.0, 0, 0]), np.zeros(3), point, body, data.qfrc_applied
        )
        mujoco.mj_step(model, data)
        np.testing.assert_allclose(ours, [*data.qpos, *data.qvel], rtol=1e-10, atol=1e-12)


def _random_params(rng) -> CartPoleParams:
    return CartPoleParams(
        cart_mass=rng.uniform(0.3, 3.0),
        pole_mass=rng.uniform(0.05, 1.0),
        pole_inertia=rng.uniform(0.0, 0.05),
        pole_com=rng.uniform(0.1, 1.0),
        gravity=rng.uniform(5.0, 15.0),
        hinge_damping=rng.uniform(0.0, 0.05),
    )


def test_the_kernel_and_the_plant_algebra_give_the_same_dynamics():
    """theta'' of the compiled kernel is the plant's, and the plant's (x'', theta'') solve
    the cart-pole's Lagrange equations, written here afresh as a 2x2 linear system."""
    from smcsim import kernels

    rng = np.random.default_rng(5)
    for _ in range(50):
        p = _random_params(rng)
        nominal = CartPoleNominal(params=p)
        theta, rate, force = rng.uniform(-3, 3), rng.uniform(-6, 6), rng.uniform(-30, 30)
        x_acc, theta_acc = nominal.accelerations(np.array(theta), np.array(rate), force)
        q = nominal.row_params(1)
        f, g = kernels.cartpole_affine.py_func(kernels.CARTPOLE, theta, rate, q, 0)
        assert f + g * force == pytest.approx(float(theta_acc), rel=1e-12, abs=1e-12)
        ml, c, s = p.pole_mass * p.pole_com, np.cos(theta), np.sin(theta)
        mass = np.array([[p.cart_mass + p.pole_mass, ml * c], [ml * c, p.hinge_inertia]])
        rhs = np.array([force + ml * rate**2 * s, ml * p.gravity * s - p.hinge_damping * rate])
        np.testing.assert_allclose(
            [x_acc, theta_acc], np.linalg.solve(mass, rhs), rtol=1e-10, atol=1e-10
        )


def test_the_swingup_force_for_an_acceleration_inverts_the_plant():
    from smcsim.control.controllers import PIDController
    from smcsim.control.swingup import SwingUpController

    rng = np.random.default_rng(6)
    for _ in range(50):
        p = _random_params(rng)
        swing = SwingUpController(
            params=p, balance=PIDController(1.0, 0.0, 0.0, -1.0, 0.01), force_limit=10.0
        )
        theta = rng.uniform(-3, 3, 8)
        rate = rng.uniform(-6, 6, 8)
        accel = rng.uniform(-20, 20, 8)
        force = swing.force_for_acceleration(accel, theta, rate)
        x_acc, _ = CartPoleNominal(params=p).accelerations(theta, rate, force)
        np.testing.assert_allclose(x_acc, accel, rtol=1e-9, atol=1e-9)


def _accelerations(nominal, theta, rate, force):
    return np.array(nominal.accelerations(np.array(theta), np.array(rate), force))


def test_the_upright_linearisation_is_the_plants_jacobian():
    from smcsim.plants.cartpole import upright_linearisation

    rng = np.random.default_rng(7)
    for _ in range(20):
        p = _random_params(rng)
        p = CartPoleParams(**{**p.__dict__, "hinge_damping": 0.0})
        a, b = upright_linearisation(
            p.cart_mass, p.pole_mass, p.pole_com, p.hinge_inertia, p.gravity
        )
        h = 1e-6
        accel = functools.partial(_accelerations, CartPoleNominal(params=p))

        d_theta = (accel(h, 0.0, 0.0) - accel(-h, 0.0, 0.0)) / (2 * h)
        d_rate = (accel(0.0, h, 0.0) - accel(0.0, -h, 0.0)) / (2 * h)
        d_force = (accel(0.0, 0.0, h) - accel(0.0, 0.0, -h)) / (2 * h)
        np.testing.assert_allclose(a[2:, 1], d_theta, rtol=1e-6)
        np.testing.assert_allclose(a[2:, 3], d_rate, atol=1e-8)
        np.testing.assert_allclose(b[2:, 0], d_force, rtol=1e-6)
        np.testing.assert_array_equal(a[:2], [[0, 0, 1, 0], [0, 0, 0, 1]])
        np.testing.assert_array_equal(a[2:, [0, 2]], 0.0)
