"""The compiled swing-up controller (:class:`smcsim.sim.fused.CompiledSwingUp`) against its
Python reference, :class:`smcsim.control.swingup.SwingUpController`: the same run, period
for period, with every balance law, the observer on and off, the capture by the LQR and by
the law, per-run gains, delay and noise."""

from __future__ import annotations

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.control.swingup import PLAIN_SWINGUP
from smcsim.sim import fused
from smcsim.sim.engine import simulate

PLAIN = {
    ("swing_capture_angle" if k == "capture_angle" else f"swing_{k}"): v
    for k, v in PLAIN_SWINGUP.items()
    if k not in ("energy_observer", "capture_lqr")
} | {"swing_observer": "off", "swing_capture": "law"}

CASES = {
    "swing-up": ("cartpole-swingup", {}),
    "rig pid-smc": ("cartpole-balance-rig", {}),
    "rig lqr with its cart integral": ("cartpole-balance-rig", {"balance_law": "lqr"}),
    "rig pid": ("cartpole-balance-rig", {"balance_law": "pid"}),
    "rig 1-SMC with sat": ("cartpole-balance-rig", {"balance_law": "smc", "switching": "sat"}),
    "rig super-twisting": ("cartpole-balance-rig", {"reaching_law": "super-twisting"}),
    "rig discrete": ("cartpole-balance-rig", {"reaching_law": "discrete"}),
    "plain swing-up, no observer": ("cartpole-swingup", PLAIN),
    "lqr, mismatch, delay and noise": (
        "cartpole-swingup",
        {
            "balance_law": "lqr",
            "true_pole_mass": 0.13,
            "true_slider_friction": 0.4,
            "delay_periods": 1,
            "noise_theta": 0.002,
            "noise_theta_dot": 0.02,
        },
    ),
}


def _pair(name: str, overrides: dict, n: int = 1, batch=None):
    setup = sc.build(sc.load(name, overrides), "swingup", n=n, batch=batch)
    python = simulate(setup.spec, setup.controller, compiled=False)
    compiled = simulate(setup.spec, fused.CompiledSwingUp(setup.controller, n), compiled=False)
    return python, compiled


@pytest.mark.parametrize("case", list(CASES))
def test_the_compiled_swing_up_is_the_python_one_period_for_period(case):
    python, compiled = _pair(*CASES[case])
    assert python.status == compiled.status
    np.testing.assert_array_equal(python.mode, compiled.mode)
    np.testing.assert_allclose(compiled.state, python.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.control, python.control, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compiled.sliding, python.sliding, rtol=0, atol=1e-9)


def test_per_run_gains_and_models_stay_per_run():
    batch = {
        "swing_energy_gain": np.array([500.0, 200.0, 900.0]),
        "swing_lean_kx": np.array([0.3, 0.1, 0.6]),
        "true_pole_mass": np.array([0.1, 0.13, 0.08]),
        "kp": np.array([105.0, 80.0, 140.0]),
    }
    python, compiled = _pair("cartpole-swingup", {}, n=3, batch=batch)
    np.testing.assert_array_equal(python.mode, compiled.mode)
    np.testing.assert_allclose(compiled.state, python.state, rtol=0, atol=1e-12)
    assert not np.array_equal(compiled.state[0], compiled.state[1])  # the gains acted


def test_the_engine_steps_the_swing_up_compiled_by_default():
    setup = sc.build(sc.load("cartpole-swingup", {"duration": 0.5}), "swingup")
    assert fused.swingup_compilable(setup.controller)
    default = simulate(setup.spec, setup.controller)
    python = simulate(setup.spec, setup.controller, compiled=False)
    np.testing.assert_allclose(default.state, python.state, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="no compiled form"):
        fused.CompiledSwingUp(setup.controller.balance, 1)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"balance_law": "lqr"},
        {"reaching_law": "discrete"},  # leaves the track: status and last sample as in Python
        {"true_slider_friction": 0.8, "true_pole_mass": 0.07},
    ],
)
def test_on_the_twin_the_whole_loop_runs_compiled_as_the_period_loop_does(overrides):
    """On the twin the swing-up runs inside the compiled closed loop (the track's end
    checked there too); the run is the engine's period-by-period one on the same plant."""
    name = "cartpole-swingup" if "true_pole_mass" in overrides else "cartpole-balance-rig"
    setup = sc.build(sc.load(name, {**overrides, "plant": "twin"}), "swingup", n=2)
    assert fused.supported(setup.spec.plant, fused.CompiledSwingUp(setup.controller, 2))
    whole = simulate(setup.spec, setup.controller)
    period = simulate(setup.spec, setup.controller, compiled=False)
    assert whole.status == period.status
    np.testing.assert_array_equal(whole.valid_samples, period.valid_samples)
    np.testing.assert_array_equal(whole.mode, period.mode)
    for signal in ("state", "output", "control", "applied"):
        np.testing.assert_allclose(
            getattr(whole, signal), getattr(period, signal), rtol=0, atol=1e-12, err_msg=signal
        )
