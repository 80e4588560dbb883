"""Anti-windup (conditional integration): the integral is held while the command is
saturated in the direction it would push, and nothing changes when nothing saturates."""

from __future__ import annotations

import numpy as np

from smcsim import scenarios as sc
from smcsim.control.controllers import ControllerState, PIDController, integrate
from smcsim.scenarios.cartpole import PLAIN_SWINGUP_SETTINGS
from smcsim.sim.engine import simulate


def test_integral_is_held_only_while_pushing_further_into_saturation():
    z, e = np.zeros(4), np.array([1.0, 1.0, -1.0, 1.0])
    u = np.array([20.0, 20.0, 20.0, 5.0])
    direction = np.array([1.0, -1.0, 1.0, 1.0])
    got = integrate(z, e, 0.1, u, direction, (-10.0, 10.0))
    # held: saturated high and pushing up; else integrates (pulls back, or not saturated)
    np.testing.assert_array_equal(got, [0.0, 0.1, -0.1, 0.1])
    np.testing.assert_array_equal(integrate(z, e, 0.1, u, direction, None), z + 0.1 * e)


def test_pid_integral_stays_bounded_while_saturated():
    pid = PIDController(
        kp=1.0, ki=1.0, kd=0.0, input_sign=1.0, control_period=0.1, windup_limits=(-1.0, 1.0)
    )
    state = ControllerState(np.zeros(1))
    for _ in range(1000):  # a constant error of 5 with the actuator at its limit
        out, state = pid.step(state, 0.0, np.array([-5.0]), np.array([0.0]), (0.0, 0.0, 0.0))
    assert out.u[0] > 1.0 and abs(state.integral[0]) <= 0.1 + 1e-12


def _tank(aw, controller="pid-smc", **kw):
    config = sc.load("tank-leak", {"anti_windup": aw, **kw})
    return config, sc.run(config, controller)


def test_tank_overshoot_goes_with_the_windup():
    for aw, low, high in (("off", 3.0, 5.0), ("on", 0.0, 0.5)):
        config, r = _tank(aw)
        peak = r.output[0, r.time < 400].max() - 30.0  # first set point: 30 cm from 20 cm
        assert low <= peak <= high, (aw, peak)
    config, r = _tank("on")
    assert sc.scenario_metrics(config, r)["settling_time_s"] < 450


def test_nothing_changes_when_nothing_saturates():
    # the PID on a small tank step never saturates the pump (compiled whole loop)
    kw = {"ref_levels": "20.5", "ref_times": "0", "duration": 200.0, "leak_k": 0.0}
    on, off = _tank("on", "pid", **kw)[1], _tank("off", "pid", **kw)[1]
    assert not np.any((on.applied <= 0.0) | (on.applied >= 400.0))
    np.testing.assert_array_equal(on.state, off.state)
    # the cart-pole with a limit it never reaches (MuJoCo, Python loop)
    runs = [
        sc.run(sc.load("cartpole-balance", {"force_limit": 1e5, "anti_windup": aw}), "pid-smc")
        for aw in ("on", "off")
    ]
    assert np.abs(runs[0].applied).max() < 1e5
    np.testing.assert_array_equal(runs[0].state, runs[1].state)


def test_compiled_and_python_anti_windup_agree():
    config = sc.load("tank-leak", {"duration": 600.0})
    setup = sc.build(config, "pid-smc")
    assert setup.controller.windup_limits == (0.0, 400.0)
    fast = simulate(setup.spec, setup.controller)
    slow = simulate(setup.spec, setup.controller, compiled=False)
    np.testing.assert_allclose(fast.state, slow.state, rtol=1e-9, atol=1e-9)


def test_on_by_default_under_a_limit_and_off_reproduces_the_paper():
    limited = sc.build(sc.load("cartpole-balance", {"force_limit": 10.0}), "pid-smc").controller
    assert limited.windup_limits == (-10.0, 10.0)
    assert sc.build(sc.load("cartpole-balance"), "pid-smc").controller.windup_limits is None
    off = sc.load("cartpole-balance", {"force_limit": 10.0, "anti_windup": "off"})
    assert sc.build(off, "pid").controller.windup_limits is None
    swing = sc.build(sc.load("cartpole-swingup"), "swingup").controller
    assert swing.balance.windup_limits == (-10.0, 10.0)


def test_the_papers_k_still_fails_the_swingup_with_anti_windup_and_why():
    # the failure is a relay, not windup: the saturated law commands far beyond 10 N in
    # nearly every period after capture and the pole's swing grows, integral held or not
    for aw in ("on", "off"):
        settings = {**PLAIN_SWINGUP_SETTINGS, "k": 35.0, "anti_windup": aw}
        r = sc.run(sc.load("cartpole-swingup", settings))
        nv = int(r.valid_samples[0])
        start = int(np.flatnonzero(r.mode[0, :nv] > 0)[0])
        command = (r.control_eq + r.control_sw)[0, start:nv]
        assert r.status[0].value == "left_track"
        assert np.mean(np.abs(command) > 10.0) > 0.9 and np.abs(command).max() > 1000.0
        theta = np.abs(r.state[0, start:nv, 1])
        assert theta[150:200].max() > 1.5 * theta[:50].max()  # grows from 0.34 rad


def test_the_papers_k_fails_after_the_lqr_capture_too():
    # the default swing-up hands a settled pole to the law; with k = 35 the law then
    # saturates in nearly every period of balance and the pole is not held
    r = sc.run(sc.load("cartpole-swingup", {"k": 35.0}))
    nv = int(r.valid_samples[0])
    balance = r.mode[0, :nv] == 2
    command = (r.control_eq + r.control_sw)[0, :nv][balance]
    assert balance.any() and np.mean(np.abs(command) > 10.0) > 0.8
    assert not sc.scenario_metrics(sc.load("cartpole-swingup", {"k": 35.0}), r)["success"]
    assert sc.scenario_metrics(sc.load("cartpole-swingup"), sc.run(sc.load("cartpole-swingup")))[
        "success"
    ]
