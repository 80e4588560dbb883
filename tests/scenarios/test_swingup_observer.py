"""The swing-up's energy observer: parameter-free at each apex and between apexes, and it
learns the losses; the rate dead band that keeps sensor noise from stalling the pump."""

from __future__ import annotations

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.control.swingup import SwingUpController
from smcsim.sim.engine import simulate


def _observe(monkeypatch, **overrides):
    log = []
    original = SwingUpController._energy

    def spy(self, state, theta, theta_dot, mode, *rest):
        out = original(self, state, theta, theta_dot, mode, *rest)
        log.append((theta.copy(), theta_dot.copy(), out[1].copy(), out[2].copy(), mode.copy()))
        return out

    monkeypatch.setattr(SwingUpController, "_energy", spy)
    config = sc.load("cartpole-swingup", {"swing_observer": "on", **overrides})
    # the Python reference, which the spy sees (the compiled one is held to it)
    return simulate(*_setup(config), compiled=False), log


def _setup(config):
    setup = sc.build(config, "swingup")
    return setup.spec, setup.controller


def _true_energy(theta, theta_dot, m=0.1, com=0.3, inertia=0.006):
    omega2 = m * 9.8 * com / (inertia + m * com * com)
    return theta_dot**2 / (2 * omega2) + np.cos(theta) - 1.0


CASES = [  # pole mass, hinge damping, cart mass, motor gain
    (0.13, 0.0, 1.0, 1.0),
    (0.07, 0.0, 1.0, 1.0),
    (0.1, 0.008, 1.0, 1.0),
    (0.1, 0.0, 0.7, 1.15),  # the cart moves 1.6 x what the model commands
    (0.1, 0.0, 1.3, 0.85),  # and 0.65 x
]


@pytest.mark.parametrize(("mass", "damping", "cart", "motor"), CASES)
def test_observer_follows_the_true_energy_of_a_plant_it_does_not_know(
    monkeypatch, mass, damping, cart, motor
):
    _, log = _observe(
        monkeypatch,
        true_pole_mass=mass,
        true_hinge_damping=damping,
        true_cart_mass=cart,
        true_motor_gain=motor,
        duration=2.0,
    )
    first = next((k for k, row in enumerate(log) if row[4][0] != 0), len(log))  # to capture
    swinging = list(range(first))
    errors, model_errors = [], []
    for k in swinging[20:]:
        theta, theta_dot, observed = log[k][0][0], log[k][1][0], log[k][2][0]
        truth = _true_energy(theta, theta_dot, m=mass)
        errors.append(abs(observed - truth))
        model_errors.append(abs(_true_energy(theta, theta_dot) - truth))
    loss = log[swinging[-1]][3][0]
    if damping:  # the model's energy formula is right here, but the pole loses energy
        assert np.median(errors) < 0.06 and loss > 0.005  # learned only at each apex
    else:  # the observer needs neither the pendulum nor the cart and its motor
        assert np.median(errors) < 0.02 and loss < 0.02
    if mass != 0.1:
        assert np.median(errors) < 0.5 * np.median(model_errors)


def test_observer_keeps_the_nominal_swingup():
    for observer in ("on", "off"):
        config = sc.load("cartpole-swingup", {"swing_observer": observer})
        r = simulate(*_setup(config))
        metrics = sc.scenario_metrics(config, r)
        assert metrics["success"] and metrics["swingup_time_s"] < 3.0, observer


def _pump_signs(deadband: float, rng: np.random.Generator) -> np.ndarray:
    """The swing-up's force at rest, hanging, over 50 periods of pole-rate noise."""
    config = sc.load("cartpole-swingup", {"swing_rate_deadband": deadband})
    controller = sc.build(config, "swingup").controller
    state = controller.init(1)
    signs = []
    for k in range(50):
        plant = np.array([[0.0, np.pi, 0.0, rng.normal(0.0, 0.01)]])
        out, state = controller.step(state, 0.01 * k, plant[:, 1], plant[:, 3], (0, 0, 0), plant)
        signs.append(np.sign(out.u[0]))
    return np.array(signs)


def test_rate_dead_band_keeps_noise_from_flipping_the_pump():
    # sigma = 0.01 rad/s of rate noise on a pole at rest: without the dead band the pump's
    # direction is the noise's sign and the cart only jitters; with it the cart kicks off
    # one way and stays so until the pole really swings
    jitter = _pump_signs(0.0, np.random.default_rng(0))
    kick = _pump_signs(0.05, np.random.default_rng(0))
    assert np.count_nonzero(np.diff(jitter)) > 10
    assert np.all(kick == kick[0]) and kick[0] != 0
