"""Each metric on signals with known answers; inapplicable metrics are None."""

import math

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.result import SimResult, Status
from smcsim.sim.metrics import METRIC_KEYS, compute_metrics

DT = 1e-3


def make_result(e, *, u=None, s=None, phi=np.nan, limits=None, cart=None, ref=0.0):
    e = np.asarray(e, dtype=float)[None, :]
    nt = e.shape[1]
    u = np.zeros_like(e) if u is None else np.asarray(u, dtype=float)[None, :]
    s = np.full_like(e, np.nan) if s is None else np.asarray(s, dtype=float)[None, :]
    names = ("y",) if cart is None else ("cart_position_m", "theta_rad")
    state = (
        (ref - e)[..., None]
        if cart is None
        else np.stack([np.asarray(cart)[None], ref - e], axis=-1)
    )
    return SimResult(
        time=np.arange(nt) * DT,
        state=state,
        output=ref - e,
        reference=np.full_like(e, ref),
        error=e,
        sliding=s,
        control=u,
        control_eq=u,
        control_sw=np.zeros_like(u),
        applied=u,
        disturbance=np.zeros_like(e),
        mode=np.zeros(e.shape, np.int8),
        error_rate=np.gradient(e[0], DT)[None],
        status=(Status.OK,),
        valid_samples=np.array([nt]),
        control_period=DT,
        physics_step=DT,
        state_names=names,
        boundary_layer=np.array([phi]),
        control_limits=limits,
    )


def test_first_order_decay_closed_forms():
    tau, e0, t = 0.2, 2.0, np.arange(5000) * DT
    e = e0 * np.exp(-t / tau)
    m = compute_metrics(make_result(e), transient_s=1.0)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9), abs=2 * DT)
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50), abs=2 * DT)
    assert m["overshoot_pct"] == 0.0
    # left rectangle rule on a decreasing integrand: error within f(0) dt
    assert m["ise"] == pytest.approx(e0**2 * tau / 2, abs=e0**2 * DT)
    assert m["iae"] == pytest.approx(e0 * tau, abs=e0 * DT)
    assert m["itae"] == pytest.approx(e0 * tau**2, rel=5e-3)
    late = e[t >= 1.0]
    assert m["rmse"] == pytest.approx(np.sqrt(np.mean(late**2)))
    assert m["max_abs_error"] == pytest.approx(e0 * math.exp(-1.0 / tau), rel=1e-2)
    assert m["steady_state_error"] == pytest.approx(np.mean(e[-500:]))


def test_second_order_overshoot_closed_form():
    zeta, wn, t = 0.3, 10.0, np.arange(6000) * DT
    wd = wn * math.sqrt(1 - zeta**2)
    # error of a unit step response of a standard second-order system
    e = np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    m = compute_metrics(make_result(e))
    expected = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m["overshoot_pct"] == pytest.approx(expected, rel=1e-3)
    ts = m["settling_time_s"]
    k = round(ts / DT)
    assert np.all(np.abs(e[k:]) <= 0.02) and abs(e[k - 1]) > 0.02
    envelope = math.log(1 / (0.02 * math.sqrt(1 - zeta**2))) / (zeta * wn)
    assert envelope - math.pi / wd < ts <= envelope + DT


def test_control_metrics():
    u = np.tile([1.0, -1.0], 50)
    m = compute_metrics(make_result(np.ones(100), u=u, limits=(-1.0, 2.0)))
    assert m["control_tv"] == pytest.approx(2.0 * 99)
    assert m["max_abs_u"] == 1.0
    assert m["saturated_fraction"] == pytest.approx(0.5)


def test_sliding_metrics():
    t = np.arange(1000) * DT
    s = 4.0 * np.exp(-t / 0.1)
    m = compute_metrics(make_result(np.zeros(1000), s=s, phi=0.5))
    assert m["reaching_time_s"] == pytest.approx(0.1 * math.log(8), abs=2 * DT)
    assert m["lyapunov_decrease_fraction"] == 1.0
    growing = make_result(np.zeros(100), s=np.linspace(1, 5, 100), phi=0.5)
    assert compute_metrics(growing)["lyapunov_decrease_fraction"] == 0.0


def test_cart_position_metric():
    cart = np.linspace(0, -3.5, 100)
    m = compute_metrics(make_result(np.zeros(100), cart=cart))
    assert m["max_abs_cart_position_m"] == pytest.approx(3.5)


def test_inapplicable_metrics_are_none_not_zero():
    m = compute_metrics(make_result(np.zeros(100)))  # no initial error, no surface, no limit
    for key in (
        "rise_time_s",
        "settling_time_s",
        "overshoot_pct",
        "saturated_fraction",
        "reaching_time_s",
        "lyapunov_decrease_fraction",
        "max_abs_cart_position_m",
    ):
        assert m[key] is None, key
    assert set(m) == set(METRIC_KEYS)
    never = compute_metrics(make_result(np.ones(100)))
    assert never["rise_time_s"] is None and never["settling_time_s"] is None
    sine = compute_metrics(make_result(np.sin(np.arange(100) * 0.1) + 1), step_response=False)
    assert sine["rise_time_s"] is None and sine["ise"] is not None


def test_chatter_power_is_the_share_of_the_command_above_the_stated_frequency():
    from smcsim.sim.metrics import power_above

    dt = 0.01
    t = np.arange(1000) * dt
    slow, fast = np.sin(2 * np.pi * 0.5 * t), np.sin(2 * np.pi * 10.0 * t)
    assert power_above(3.0 + slow, dt, 2.0) == pytest.approx(0.0, abs=1e-12)
    assert power_above(fast, dt, 2.0) == pytest.approx(1.0, abs=1e-12)
    # powers add: amplitudes 1 and 2 at 0.5 Hz and 10 Hz give 4 / 5 above 2 Hz
    assert power_above(slow + 2 * fast, dt, 2.0) == pytest.approx(0.8, abs=1e-9)
    assert power_above(np.full(100, 7.0), dt, 2.0) == 0.0
    assert power_above(fast, dt, 50.0) is None  # at the Nyquist frequency: nothing above


def test_a_limit_cycle_shows_in_the_final_activity_metrics_the_success_rule_lets_through():
    """A 10 Hz command dither and a 0.01 rad output cycle pass |e| <= 0.05 rad; the final
    window's peak-to-peak, mean |u| and chatter power report them."""
    import dataclasses

    from smcsim import scenarios as sc

    config = sc.load("cartpole-balance", {"dist": "none"})
    result = sc.run(config)
    t = result.time
    cycle = 0.005 * np.sin(2 * np.pi * 10.0 * t)
    dithered = dataclasses.replace(
        result,
        output=result.output + cycle,
        error=result.error - cycle,
        applied=result.applied + 2.0 * np.sign(np.sin(2 * np.pi * 10.0 * t)),
    )
    quiet, noisy = sc.scenario_metrics(config, result), sc.scenario_metrics(config, dithered)
    assert quiet["success"] and noisy["success"]
    assert quiet["final_error_ptp"] < 1e-3 and noisy["final_error_ptp"] == pytest.approx(
        0.01, rel=0.05
    )
    assert noisy["final_mean_abs_u"] > 1.9 > 10 * quiet["final_mean_abs_u"]
    assert noisy["chatter_power_fraction"] > 0.9
    assert noisy["mean_abs_u_steady"] > 1.9


def test_a_plant_that_no_command_reaches_has_no_effort():
    """A delay longer than the run: the plant receives nothing, so every metric of the
    applied command is 0 (the law's own command is not what the plant gets)."""
    config = sc.load("vdp-track", {"duration": 3, "delay_periods": 1000})
    result = sc.run(config)
    m = sc.scenario_metrics(config, result)
    assert np.all(result.applied == 0.0) and np.abs(result.control).max() > 100
    assert m["max_abs_u"] == 0.0 and m["mean_abs_u_steady"] == 0.0
    assert m["control_tv_steady"] == 0.0


def test_the_applied_command_is_the_one_that_has_arrived():
    """cartpole-swingup with 100 periods of delay: the cart stays put for 1 s while the
    applied force is 0; from then on it is the command of 100 periods earlier, clipped."""
    delay = 100
    config = sc.load("cartpole-swingup", {"delay_periods": delay, "duration": 1.5})
    result = sc.run(config)
    assert np.all(result.applied[0, :delay] == 0.0)
    assert np.abs(result.state[0, :delay, 0]).max() < 1e-9  # the cart has not moved
    limit = float(config["force_limit"])
    expected = np.clip(result.control[0, :-delay], -limit, limit)
    np.testing.assert_array_equal(result.applied[0, delay:], expected)
