"""The swing-up's energy observer: parameter-free at each apex, and it learns the losses."""

from __future__ import annotations

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.engine import simulate
from smcsim.swingup import SwingUpController


def _observe(monkeypatch, **overrides):
    log = []
    original = SwingUpController._energy

    def spy(self, state, theta, theta_dot, mode):
        out = original(self, state, theta, theta_dot, mode)
        log.append((theta.copy(), theta_dot.copy(), out[1].copy(), out[2].copy(), mode.copy()))
        return out

    monkeypatch.setattr(SwingUpController, "_energy", spy)
    config = sc.load("cartpole-swingup", {"swing_observer": "on", **overrides})
    return simulate(*_setup(config)), log


def _setup(config):
    setup = sc.build(config, "swingup")
    return setup.spec, setup.controller


def _true_energy(theta, theta_dot, m=0.1, com=0.3, inertia=0.006):
    omega2 = m * 9.8 * com / (inertia + m * com * com)
    return theta_dot**2 / (2 * omega2) + np.cos(theta) - 1.0


@pytest.mark.parametrize(("mass", "damping"), [(0.13, 0.0), (0.07, 0.0), (0.1, 0.008)])
def test_observer_follows_the_true_energy_of_a_pendulum_it_does_not_know(monkeypatch, mass,
                                                                         damping):  # fmt: skip
    _, log = _observe(monkeypatch, true_pole_mass=mass, true_hinge_damping=damping,
                      duration=2.0)  # fmt: skip
    swinging = [k for k, row in enumerate(log) if row[4][0] == 0]
    errors, model_errors = [], []
    for k in swinging[20:]:
        theta, theta_dot, observed = log[k][0][0], log[k][1][0], log[k][2][0]
        truth = _true_energy(theta, theta_dot, m=mass)
        errors.append(abs(observed - truth))
        model_errors.append(abs(_true_energy(theta, theta_dot) - truth))
    loss = log[swinging[-1]][3][0]
    if damping:  # the model's energy formula is right here, but the pole loses energy
        assert np.median(errors) < 0.06 and loss > 0.005
    else:  # the model's energy is off by the unknown pendulum; the observer is closer
        assert np.median(errors) < np.median(model_errors) and np.median(errors) < 0.03
        assert loss < 0.02


def test_observer_keeps_the_nominal_swingup():
    for observer in ("on", "off"):
        config = sc.load("cartpole-swingup", {"swing_observer": observer})
        r = simulate(*_setup(config))
        metrics = sc.scenario_metrics(config, r)
        assert metrics["success"] and metrics["swingup_time_s"] < 3.0, observer
