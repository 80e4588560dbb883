"""The balance after a swing-up designed from the model it is given (``balance_design=model``):
the weights of Bryson's rule in closed form, quiet on every foreign model where the
paper's law with our pole's gains limit-cycles, and no weight accepted and then ignored."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.adapters.policy import make_policy, run_policy
from smcsim.control.lqr import BALANCE_BANDS, CartPoleLQR, model_weights, pole_frequency
from smcsim.models.foreign import NAMES, foreign_models, hanging_state, swingup_outcome
from smcsim.plants.cartpole import CartPoleParams, wrap_angle
from smcsim.plants.mjcf import build_model, read_cartpole

OURS = CartPoleParams(cart_mass=1.0, pole_mass=0.1, pole_inertia=0.006, pole_com=0.3)
QUIET_S = 3.0  # the last seconds of a 10 s run over which a balance must be quiet


def test_model_weights_are_brysons_rule_on_the_bands_and_the_poles_frequency():
    """omega = sqrt(m g l / (I + m l^2)) = sqrt(0.294 / 0.015) for our pole; each weight
    is 1 / tolerance^2 with the rates' tolerances the bands times omega, and the effort's
    1 / F_max^2."""
    omega = np.sqrt(0.1 * 9.8 * 0.3 / (0.006 + 0.1 * 0.3**2))
    assert pole_frequency(OURS) == pytest.approx(omega, rel=1e-12)
    x_band, theta_band = BALANCE_BANDS
    weights = model_weights(OURS, 10.0)
    expected = {
        "lqr_q_x": 1 / x_band**2,
        "lqr_q_theta": 1 / theta_band**2,
        "lqr_q_x_dot": 1 / (x_band * omega) ** 2,
        "lqr_q_theta_dot": 1 / (theta_band * omega) ** 2,
        "lqr_r": 1 / 10.0**2,
    }
    assert weights == pytest.approx(expected, rel=1e-12)
    # a longer pole is slower: its rates are allowed less, so weighed more
    long = CartPoleParams(cart_mass=1.0, pole_mass=0.1, pole_inertia=0.0088, pole_com=0.5)
    assert pole_frequency(long) < omega
    assert model_weights(long, 10.0)["lqr_q_theta_dot"] > weights["lqr_q_theta_dot"]


def test_model_weights_are_per_run_where_the_model_is():
    masses = np.array([0.05, 0.1, 0.2])
    per_run = model_weights(CartPoleParams(1.0, masses, 0.006, 0.3), 10.0)
    for i, mass in enumerate(masses):
        one = model_weights(CartPoleParams(1.0, float(mass), 0.006, 0.3), 10.0)
        for key, value in one.items():
            assert np.ndim(per_run[key]) == 0 or per_run[key][i] == pytest.approx(value)
    assert np.shape(per_run["lqr_q_theta_dot"]) == (3,)


def test_the_swingups_lqr_is_designed_from_the_scenarios_model():
    config = sc.load("cartpole-swingup", {"balance_law": "lqr", "pole_com": 0.4})
    controller = sc.build(config, "swingup").controller
    params = controller.params
    expected = CartPoleLQR(params, 0.01, *_design(model_weights(params, 10.0)))
    np.testing.assert_allclose(controller.balance.gain, expected.gain, rtol=1e-12)
    weighed = sc.load(
        "cartpole-swingup", {"balance_law": "lqr", "balance_design": "weights", "pole_com": 0.4}
    )
    assert not np.allclose(sc.build(weighed, "swingup").controller.balance.gain, expected.gain)


def _design(weights: dict) -> tuple[tuple, float]:
    keys = ("lqr_q_x", "lqr_q_theta", "lqr_q_x_dot", "lqr_q_theta_dot")
    return tuple(weights[k] for k in keys), weights["lqr_r"]


def _model(name: str) -> tuple[mujoco.MjModel, dict[str, str]]:
    """A foreign model by name, or ours (the shipped MJCF with the swing-up's 10 N motor
    and +-1.5 m track), with its joint names."""
    if name == "ours":
        return build_model(track_limit=1.5, force_limit=10.0), {}
    return foreign_models()[name], NAMES


def _quiet_run(name: str, **options) -> tuple[bool, float, float]:
    """Success, mean |F| in % of the limit and theta's peak to peak over the last 3 s of
    a 10 s swing-up from hanging through make_policy (its defaults but for ``options``)."""
    model, names = _model(name)
    geometry = read_cartpole(model, **names)
    policy = make_policy(model, "swingup", control_period=0.01, **options, **names)
    qpos, qvel = hanging_state(model, geometry, np.random.default_rng(0), noise=False)
    out = run_policy(model, policy, duration=10.0, qpos0=qpos, qvel0=qvel)
    _, success = swingup_outcome(out, geometry.track_limit)
    last = out["time"] >= out["time"][-1] - QUIET_S
    force = 100.0 * np.mean(np.abs(out["force"][last])) / geometry.force_limit
    return success, float(force), float(np.ptp(wrap_angle(out["state"][last, 1])))


@pytest.mark.parametrize(
    "name", ["ours", "long-geared-rk4", "flipped-hinge", "hanging-at-zero-damped"]
)
def test_make_policys_default_balance_is_quiet_on_every_model(name):
    """Mean |F| <= 1 % of the limit and theta within 0.005 rad peak to peak over the last
    3 s, with success: the default balance, the LQR designed from each model."""
    success, force, ptp = _quiet_run(name)
    assert success and force <= 1.0 and ptp <= 0.005, (force, ptp)


def test_the_paper_law_with_our_poles_gains_limit_cycles_on_the_1_m_pole():
    """The same check on the same run fails for the PID-SMC balance, whose lean loop and
    gains were chosen on our pole: the check can tell the two apart."""
    success, force, _ = _quiet_run("long-geared-rk4", balance_law="pid-smc")
    assert success and force > 1.0, force


def test_no_lqr_weight_is_accepted_and_then_ignored_by_the_model_design():
    with pytest.raises(ValueError, match=r"lqr_q_x.*balance_design=weights"):
        sc.build(sc.load("cartpole-swingup", {"balance_law": "lqr", "lqr_q_x": 30.0}), "swingup")
    with pytest.raises(ValueError, match=r"lqr_r.*balance_design=weights"):
        sc.build(sc.load("cartpole-swingup", {"balance_law": "lqr", "lqr_r": 1.0}), "swingup")
    with pytest.raises(ValueError, match="balance_design"):
        sc.load("cartpole-swingup", {"balance_design": "bryson"})
    weighed = {"balance_law": "lqr", "balance_design": "weights", "lqr_q_x": 30.0}
    assert sc.build(sc.load("cartpole-swingup", weighed), "swingup").controller is not None
    # the integral on the cart is not derived: it is read with either design
    integral = {"balance_law": "lqr", "lqr_q_x_int": 1.0}
    law = sc.build(sc.load("cartpole-swingup", integral), "swingup").controller.balance
    assert law.integral_gain != 0.0

    model = foreign_models()["flipped-hinge"]
    with pytest.raises(ValueError, match=r"lqr_q_theta.*balance_design='weights'"):
        make_policy(model, balance_law="lqr", gains={"lqr_q_theta": 1.0}, **NAMES)
    with pytest.raises(ValueError, match="balance_design"):
        make_policy(model, balance_law="lqr", balance_design="hand", **NAMES)
    policy = make_policy(
        model, balance_law="lqr", balance_design="weights", gains={"lqr_q_theta": 1.0}, **NAMES
    )
    assert policy.controller.balance.weights[1] == 1.0
