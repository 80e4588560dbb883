"""The swing-up against plants it does not know: the LQR capture, a capture given up before
the track's end, the mismatch envelope of benchmarks/robust_swingup.py and the swing-up
time."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from smcsim import scenarios as sc
from smcsim.adapters.policy import make_policy, run_policy
from smcsim.control.swingup import CAPTURE, SWING, SwingUpState
from smcsim.models.foreign import (
    NAMES,
    foreign_models,
    hanging_state,
    perturbed_hanging,
    swingup_outcome,
)
from smcsim.plants.cartpole import CartPoleParams
from smcsim.plants.mjcf import read_cartpole
from smcsim.scenarios.cartpole import PLAIN_SWINGUP_SETTINGS
from smcsim.study import Study, run_study, summarize
from smcsim.study.envelopes import CARTPOLE_ENVELOPE, CARTPOLE_SENSOR_NOISE

ENVELOPE = CARTPOLE_ENVELOPE
NOISE = dict(CARTPOLE_SENSOR_NOISE)


def _controller(**settings):
    return sc.build(sc.load("cartpole-swingup", settings), "swingup").controller


def _linearised(p: CartPoleParams, period: float):
    """Zero-order-hold discretisation of the cart-pole linearised about upright."""
    total, big_j, ml = p.cart_mass + p.pole_mass, p.hinge_inertia, p.pole_mass * p.pole_com
    den = total * big_j - ml**2
    a = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [0, -(ml**2) * p.gravity / den, 0, 0],
            [0, total * ml * p.gravity / den, 0, 0],
        ],
        dtype=float,
    )
    b = np.array([[0.0], [0.0], [big_j / den], [-ml / den]])
    block = scipy.linalg.expm(np.block([[a, b], [np.zeros((1, 5))]]) * period)
    return block[:4, :4], block[:4, 4:]


def test_capture_gain_stabilises_the_nominal_linearisation():
    controller = _controller()
    gain = controller.capture_gain
    ad, bd = _linearised(controller.params, controller.control_period)
    assert gain.shape == (4,)
    assert np.abs(np.linalg.eigvals(ad - bd @ gain[None, :])).max() < 1.0
    assert gain[1] < 0  # F = -K z: a pole tipped towards +x is caught by pushing to +x
    # and the open loop is not: the pole alone falls
    assert np.abs(np.linalg.eigvals(ad)).max() > 1.0


def test_capture_gain_per_run_model():
    base = _controller()
    params = CartPoleParams(pole_mass=np.array([0.1, 0.13]))
    per_run = type(base)(
        params, base.balance, base.force_limit, base.track_limit, gains=base.gains
    ).capture_gain
    assert per_run.shape == (2, 4)
    np.testing.assert_allclose(per_run[0], base.capture_gain, rtol=1e-12)
    assert not np.allclose(per_run[1], per_run[0])


def _one_step(controller, x, x_dot, theta, theta_dot, mode):
    state = controller.init(1)._replace(mode=np.array([mode], dtype=np.int8))
    plant = np.array([[x, theta, x_dot, theta_dot]])
    out, new = controller.step(state, 0.0, plant[:, 1], plant[:, 3], (0, 0, 0), plant)
    assert isinstance(new, SwingUpState)
    return out.u[0], int(new.mode[0])


def test_a_capture_that_would_overrun_the_track_is_given_up():
    controller = _controller()
    a_max = 0.89 * 10.0 / 1.1  # full braking of the model
    # 1 m out, heading out at 2.5 m/s: full braking stops at 1.38 m, within 0.15 m of 1.5 m
    assert 1.0 + 2.5**2 / (2 * a_max) > 1.5 - 0.15
    force, mode = _one_step(controller, 1.0, 2.5, 0.1, 0.0, SWING)
    assert mode == SWING and force < 0  # it brakes
    # heading back in, or slow enough: captured (and here at once settled)
    assert _one_step(controller, 1.0, -2.5, 0.1, 0.0, SWING)[1] != SWING
    assert _one_step(controller, 1.0, 1.0, 0.1, 0.0, SWING)[1] != SWING
    # the plain swing-up never gives up
    plain = _controller(**PLAIN_SWINGUP_SETTINGS)
    assert _one_step(plain, 1.0, 2.5, 0.1, 0.0, SWING)[1] == CAPTURE


def _envelope(scenario: str, settings: dict, controller: str, samples: int, seed: int = 0):
    study = Study(scenario, {**NOISE, **settings}, (controller,), ENVELOPE, samples, seed=seed)
    out = run_study(study)
    primary = "final_max_abs_theta_rad" if scenario == "cartpole-swingup" else "final_max_abs_error"
    return summarize(out.rows, out.design, (controller,), primary)[controller]


@pytest.mark.slow
def test_swingup_survives_the_mismatch_envelope():
    # the target on the seed of the published figure (one of those the gains were chosen
    # on): at least 95 % of 200 samples, Wilson lower bound 0.9
    summary = _envelope("cartpole-swingup", {}, "swingup+pid-smc", 200)
    assert summary["success_rate"] >= 0.95, summary["status"]
    assert summary["success_rate_95ci"][0] >= 0.9


def test_the_plain_swingup_does_not():
    summary = _envelope("cartpole-swingup", dict(PLAIN_SWINGUP_SETTINGS), "swingup+pid-smc", 50)
    assert summary["success_rate"] < 0.5


@pytest.mark.slow
def test_balance_law_alone_survives_the_envelope():
    summary = _envelope("cartpole-balance", {"force_limit": 10.0}, "pid-smc", 200)
    assert summary["success_rate"] >= 0.99


@pytest.mark.parametrize(
    ("scenario", "settings", "controller"),
    [
        ("cartpole-swingup", {}, "swingup+pid-smc"),
        ("cartpole-balance", {"force_limit": 10.0}, "pid-smc"),
    ],
)
def test_the_envelope_on_a_seed_the_gains_were_not_chosen_on(scenario, settings, controller):
    """A short check in the default suite: 50 samples of seed 10, never used to choose the
    gains (the 200-sample runs on seed 0 are in the slow suite)."""
    summary = _envelope(scenario, settings, controller, 50, seed=10)
    assert summary["success_rate"] >= 0.9, summary["statuses"]


def test_swingup_time_on_the_projects_model():
    config = sc.load("cartpole-swingup")
    n = 20
    result = sc.run(config, n=n, batch=perturbed_hanging(n, np.random.default_rng(7)))
    metrics = [sc.scenario_metrics(config, result, i) for i in range(n)]
    assert all(m["success"] for m in metrics)
    assert np.median([m["swingup_time_s"] for m in metrics]) <= 2.2


@pytest.mark.parametrize("settings", [{}, {"swing_capture": "law"}])
def test_capture_modes_both_swing_up_the_nominal_model(settings):
    config = sc.load("cartpole-swingup", settings)
    metrics = sc.scenario_metrics(config, sc.run(config))
    assert metrics["success"] and metrics["swingup_time_s"] < 2.2


def test_swingup_time_on_the_foreign_long_pole():
    # 1 m pole of 0.1 kg on a 1 kg cart, +-10 N through a geared motor, through make_policy
    # with the scenarios' energy pump and balance, whose gains were chosen on this pole too
    model = foreign_models()["long-geared-rk4"]
    geometry = read_cartpole(model, **NAMES)
    policy = make_policy(
        model,
        "swingup",
        control_period=0.01,
        swingup_mode="energy",
        balance_law="pid-smc",
        **NAMES,
    )
    times = []
    for seed in range(9):
        qpos, qvel = hanging_state(model, geometry, np.random.default_rng(seed))
        out = run_policy(model, policy, duration=10.0, qpos0=qpos, qvel0=qvel)
        up, ok = swingup_outcome(out, geometry.track_limit)
        assert ok, seed
        times.append(up)
    assert np.median(times) <= 2.5
