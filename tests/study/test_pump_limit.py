"""The full-force energy pump, the reference of the wide envelope's swing-up: its plant is
MuJoCo's, its energy cannot rise without force, it knows when a plant is out of reach,
and the shipped swing-up does not succeed where it cannot reach."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import smcsim
from smcsim.plants.cartpole import CartPoleParams
from smcsim.plants.mjcf import build_spec
from smcsim.sim.metrics import swingup_metrics
from smcsim.study.pump_limit import full_force_pump

FORCE, TRACK = 10.0, 1.5


def _mujoco_pump(params: CartPoleParams, friction: float, horizon: float) -> float | None:
    """The same pump stepped in MuJoCo (one plant): the time upright energy is reached."""
    spec = build_spec(track_limit=TRACK, force_limit=FORCE, params=params)
    spec.joint("slider").frictionloss = friction
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[1] = np.pi
    mujoco.mj_forward(model, data)
    inertia, mgl = params.hinge_inertia, params.pole_mass * params.gravity * params.pole_com
    deceleration = 0.8 * (FORCE - friction) / (params.cart_mass + params.pole_mass)
    for k in range(round(horizon / 0.01)):
        x, theta = data.qpos
        x_dot, theta_dot = data.qvel
        weight = theta_dot * np.cos(theta)
        u = -FORCE * (np.sign(weight) if weight != 0 else -1.0)
        if abs(x + x_dot * abs(x_dot) / (2 * deceleration)) > TRACK - 0.15 and x * x_dot > 0:
            u = -np.sign(x_dot) * FORCE
        data.ctrl[0] = u
        for _ in range(10):
            mujoco.mj_step(model, data)
        energy = 0.5 * inertia * data.qvel[1] ** 2 + mgl * (np.cos(data.qpos[1]) - 1.0)
        if energy >= -0.02 * mgl:
            return (k + 1) * 0.01
    return None


@pytest.mark.parametrize(
    ("params", "friction"),
    [(CartPoleParams(), 0.0), (CartPoleParams(pole_mass=0.13, hinge_damping=0.012), 1.0)],
    ids=["nominal", "damped-with-friction"],
)
def test_the_reference_plant_is_the_engine_s(params, friction):
    ours = full_force_pump(params, force_limit=FORCE, track_limit=TRACK, slider_friction=friction)
    engine = _mujoco_pump(params, friction, 8.0)
    assert ours.reached[0] and engine is not None
    assert ours.time_s[0] == pytest.approx(engine, abs=0.03)
    assert ours.max_abs_cart_m[0] < TRACK


def test_no_force_past_the_friction_no_energy():
    # static friction above the motor's force: the cart never moves, the pole hangs
    out = full_force_pump(
        CartPoleParams(), force_limit=1.0, track_limit=TRACK, slider_friction=1.5, horizon=2.0
    )
    assert not out.reached[0]
    assert out.max_energy[0] == pytest.approx(-2.0, abs=1e-12)
    assert out.max_abs_cart_m[0] < 1e-12


def test_a_heavily_damped_light_pole_is_out_of_reach_and_a_batch_is_per_plant():
    params = CartPoleParams(pole_mass=np.array([0.1, 0.05]), hinge_damping=np.array([0.0, 0.03]))
    out = full_force_pump(params, force_limit=FORCE, track_limit=TRACK)
    assert out.reached.tolist() == [True, False]
    assert np.isnan(out.time_s[1]) and -2.0 < out.max_energy[1] < -0.02
    single = full_force_pump(
        CartPoleParams(pole_mass=0.05, hinge_damping=0.03), force_limit=FORCE, track_limit=TRACK
    )
    assert single.max_energy[0] == out.max_energy[1]


def test_the_shipped_swing_up_fails_where_the_pump_cannot_reach():
    plant = {"true_pole_mass": 0.06, "true_hinge_damping": 0.02, "true_slider_friction": 0.5}
    reach = full_force_pump(
        CartPoleParams(pole_mass=0.06, hinge_damping=0.02),
        force_limit=FORCE,
        track_limit=TRACK,
        slider_friction=0.5,
    )
    config = smcsim.load("cartpole-swingup", plant)
    result = smcsim.run(config)
    metrics = swingup_metrics(result, 0, force_limit=FORCE, track_limit=TRACK)
    assert not reach.reached[0] and not metrics["success"]
    nominal = smcsim.run(smcsim.load("cartpole-swingup"))
    assert swingup_metrics(nominal, 0, force_limit=FORCE, track_limit=TRACK)["success"]
    assert full_force_pump(CartPoleParams(), force_limit=FORCE, track_limit=TRACK).reached[0]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"track_limit": 0.0}, "track_limit"),
        ({"horizon": -1.0}, "horizon"),
        ({"brake_fraction": 1.5}, "brake_fraction"),
        ({"force_limit": 0.0}, "force_limit"),
        ({"control_period": 0.0105}, "control_period"),
    ],
)
def test_bad_input_names_its_field(kwargs, field):
    args = {"force_limit": FORCE, "track_limit": TRACK, **kwargs}
    with pytest.raises(ValueError, match=field):
        full_force_pump(CartPoleParams(), **args)
