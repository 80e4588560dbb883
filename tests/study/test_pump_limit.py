"""The reachability reference of the wide envelope's swing-up: its plant is MuJoCo's, its
energy cannot rise without force, it knows when a plant is out of reach, the shipped
swing-up does not succeed where it cannot reach, the compiled replay is its numpy
reference, and the two held-out plants the greedy pump misses are reached, on MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import smcsim
from smcsim import kernels
from smcsim.plants.cartpole import CartPoleParams
from smcsim.plants.mjcf import build_spec
from smcsim.sim.metrics import swingup_metrics
from smcsim.study.envelopes import WIDE_CARTPOLE_ENVELOPE
from smcsim.study.pump_limit import (
    _setup,
    _switching_forces,
    full_force_pump,
    reachability,
    replay,
)
from smcsim.study.vary import design, parse_variation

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


def test_the_compiled_replay_is_its_numpy_reference():
    rng = np.random.default_rng(5)
    params = CartPoleParams(
        pole_mass=np.array([0.1, 0.07, 0.13]), hinge_damping=np.array([0.0, 0.015, 0.005])
    )
    force, friction = np.array([10.0, 9.0, 11.0]), np.array([0.0, 0.9, 0.4])
    pumped = full_force_pump(
        params, force_limit=force, track_limit=TRACK, slider_friction=friction, horizon=3.0
    ).forces  # bang-bang sequences that swing the pole up
    forces = np.concatenate([pumped[:2], rng.uniform(-12, 12, (1, 300))])
    ours = replay(params, forces, force_limit=force, track_limit=TRACK, slider_friction=friction)
    plants, _ = _setup(params, force, friction, TRACK, 3.0, 0.01, 0.001, 0.02)
    time_s, max_energy, max_cart, _ = kernels.replay_cartpole_forces(
        forces, plants.rows, 0.01, 10, 0.001, TRACK - 1e-3, 0.02
    )
    np.testing.assert_array_equal(np.isnan(time_s), np.isnan(ours.time_s))
    np.testing.assert_allclose(np.minimum(max_energy, 0.0), ours.max_energy, rtol=1e-9)
    np.testing.assert_allclose(max_cart, ours.max_abs_cart_m, rtol=1e-9)
    assert (~np.isnan(time_s)).sum() >= 1 and max_energy[2] > -2.0  # both regimes
    np.testing.assert_allclose(ours.forces, np.clip(forces, -force[:, None], force[:, None]))


def test_switching_forces_are_each_periods_mean_of_the_bang_bang_force():
    _, steps = _setup(CartPoleParams(), 10.0, 0.0, TRACK, 1.0, 0.01, 0.001, 0.02)
    times = np.array([0.123, 0.1234, 0.5, 0.777])
    forces = _switching_forces(times, -1.0, 10.0, steps)
    fine = np.arange(100_000) * 1e-5 + 5e-6  # midpoints of 1e-5 s slices
    sign = -((-1.0) ** np.searchsorted(np.sort(times), fine))
    np.testing.assert_allclose(forces, 10.0 * sign.reshape(100, 1000).mean(axis=1), atol=1e-9)
    assert np.abs(forces).max() <= 10.0


def _held_out(index: int) -> dict:
    """Plant ``index`` of the wide envelope's held-out draw (docs/robustness.md)."""
    config = smcsim.load("cartpole-swingup")
    draw = design(tuple(parse_variation(v, config) for v in WIDE_CARTPOLE_ENVELOPE), 200, 1_000_003)
    return draw.sample(index)


def _params(plant: dict) -> CartPoleParams:
    """The true masses, inertia, centre of mass and hinge damping of a drawn plant."""
    return CartPoleParams(
        cart_mass=plant["true_cart_mass"],
        pole_mass=plant["true_pole_mass"],
        pole_inertia=plant["true_pole_inertia"],
        pole_com=plant["true_pole_com"],
        hinge_damping=plant["true_hinge_damping"],
    )


def _mujoco_replay(plant: dict, forces: np.ndarray) -> tuple[float | None, float]:
    """The forces on the MuJoCo model of ``plant``: when upright energy is first reached
    (None: never), and the cart's largest excursion until then."""
    params = _params(plant)
    spec = build_spec(
        track_limit=TRACK, force_limit=FORCE * plant["true_motor_gain"], params=params
    )
    spec.joint("slider").frictionloss = plant["true_slider_friction"]
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[1] = np.pi
    mujoco.mj_forward(model, data)
    mgl = params.pole_mass * params.gravity * params.pole_com
    cart = 0.0
    for k, u in enumerate(forces):
        data.ctrl[0] = u
        for _ in range(10):
            mujoco.mj_step(model, data)
            cart = max(cart, abs(data.qpos[0]))
        energy = 0.5 * params.hinge_inertia * data.qvel[1] ** 2 + mgl * (np.cos(data.qpos[1]) - 1.0)
        if energy >= -0.02 * mgl:
            return (k + 1) * 0.01, cart
    return None, cart


def _reach(plant: dict, **kwargs):
    params = _params(plant)
    return reachability(
        params,
        force_limit=FORCE * plant["true_motor_gain"],
        track_limit=TRACK,
        slider_friction=plant["true_slider_friction"],
        **kwargs,
    )


@pytest.mark.parametrize(("index", "strategy"), [(93, "recentring"), (70, "optimised")])
def test_the_held_out_plants_the_greedy_pump_misses_are_reached_on_mujoco(index, strategy):
    """Plants 70 and 93 of the held-out draw (hinge damping 0.0142 and 0.0162): the greedy
    pump's braking on the 1.5 m track stops it; the pump with recentring reaches 93, the
    optimised force sequence 70, before the success window opens (8 s), and the same
    forces do on the MuJoCo model of the plant, the cart on the track."""
    plant = _held_out(index)
    assert plant["true_hinge_damping"] == pytest.approx({70: 0.0142, 93: 0.0162}[index], abs=1e-4)
    reach = _reach(plant)
    assert reach.strategy[0] == strategy and reach.reached[0]
    assert reach.time_s[0] <= 8.0
    engine, cart = _mujoco_replay(plant, reach.forces[0])
    assert engine is not None and engine <= 8.0
    assert engine == pytest.approx(reach.time_s[0], abs=0.05)
    assert cart < TRACK - 1e-3
    if strategy == "optimised":  # the recentring grid alone does not reach it
        assert not _reach(plant, optimise=False).reached[0]
