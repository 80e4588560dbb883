"""Delay compensation: with an exact model the predicted loop is the undelayed one,
shifted by the delay; on the MuJoCo cart-pole it carries the paper's gains through
delays that otherwise diverge."""

from __future__ import annotations

import numpy as np
import pytest

from smcsim import scenarios as sc

REGULATION = {"ref_amp": 0.0, "dist": "none", "duration": 4.0}


@pytest.mark.parametrize("law", ["pid-smc", "lqr", "pid"])
def test_on_its_own_model_the_compensated_loop_is_the_undelayed_one_shifted(law):
    """Van der Pol, model = plant, no disturbance: after the delay's first D periods (the
    motor gets nothing yet) the compensated loop runs as the undelayed one started from the
    state it has reached, to the prediction's integration error."""
    delay = 3
    config = sc.load("vdp-track", {**REGULATION, "delay_periods": delay, "delay_comp": "on"})
    late = sc.run(config, law)
    x_d = late.state[0, delay]
    start = {**REGULATION, "x10": float(x_d[0]), "x20": float(x_d[1])}
    early = sc.run(sc.load("vdp-track", {**start, "duration": 4.0 - delay * 0.01}), law)
    n = early.time.size
    np.testing.assert_allclose(late.output[0, delay : delay + n], early.output[0], atol=1e-7)
    # the command of period k reaches the plant at k + D: there it is the undelayed loop's
    np.testing.assert_allclose(late.control[0, :n], early.control[0], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(
        late.applied[0, delay : delay + n], early.applied[0], rtol=1e-6, atol=1e-6
    )
    assert np.all(late.applied[0, :delay] == 0.0)  # nothing reaches the plant before then


@pytest.mark.parametrize("scenario", ["vdp-track", "tank-leak"])
def test_the_compiled_prediction_is_its_numpy_reference(scenario):
    """Per run its own delay (0 to 7 periods), its own commands in flight and parameter
    rows: the one compiled call and the numpy carry agree to rounding."""
    rng = np.random.default_rng(3)
    n = 6
    periods = np.array([0, 1, 2, 3, 5, 7])
    config = sc.load(scenario, {"delay_periods": 7, "delay_comp": "on"})
    setup = sc.build(config, "pid-smc")
    law = setup.controller
    state = law.init(n)
    scale = 40.0 if scenario == "tank-leak" else 1.0
    state = state._replace(in_flight=scale * rng.uniform(0.2, 1.0, state.in_flight.shape))
    predictor = type(law)(law.law, law.model, periods, law.control_period, law.limits)
    y = rng.uniform(5, 20, n) if scenario == "tank-leak" else rng.uniform(-1, 1, n)
    y_dot = np.zeros(n) if scenario == "tank-leak" else rng.uniform(-1, 1, n)
    fast = predictor._predict_output(0.0, y, y_dot, state)
    slow = predictor._predict_output(0.0, y, y_dot, state, compiled=False)
    assert state.rows is not None  # the model has a kernel: the compiled path ran
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)
    assert fast[0][0] == y[0] and np.all(fast[0][1:] != y[1:])  # 0 periods: unchanged


def test_without_compensation_the_same_delay_is_a_different_loop():
    config = sc.load("vdp-track", {**REGULATION, "delay_periods": 3, "x10": 0.5})
    plain = sc.run(config, "pid-smc")
    comp = sc.run(config.with_overrides({"delay_comp": "on"}), "pid-smc")
    assert np.max(np.abs(plain.output - comp.output)) > 1e-3


def test_the_papers_law_survives_three_periods_of_delay_with_prediction():
    """cartpole-balance with the paper's gains diverges with one period of delay; with
    delay_comp=on it balances through three (the MuJoCo plant is not the model exactly)."""
    base = sc.load("cartpole-balance", {"dist": "none"})
    one = sc.run(base.with_overrides({"delay_periods": 1}), "pid-smc")
    assert one.status[0].value == "diverged"
    config = base.with_overrides({"delay_periods": 3, "delay_comp": "on"})
    metrics = sc.scenario_metrics(config, sc.run(config, "pid-smc"))
    assert metrics["success"], metrics


def test_the_swingup_predicts_its_whole_state():
    config = sc.load("cartpole-swingup", {"delay_periods": 2, "delay_comp": "on"})
    metrics = sc.scenario_metrics(config, sc.run(config))
    assert metrics["success"], metrics


def test_compensation_predicts_whole_periods_only():
    with pytest.raises(ValueError, match="delay_steps must be 0"):
        sc.build(sc.load("vdp-track", {"delay_steps": 3, "delay_comp": "on"}), "pid-smc")
    with pytest.raises(ValueError, match="delay_comp must be one of off, on"):
        sc.load("vdp-track", {"delay_comp": "yes"})


@pytest.mark.parametrize("periods", [1, 3])
def test_make_policy_predicts_over_the_delay_of_a_delayed_mujoco_loop(periods):
    """The paper's law through make_policy on our MJCF, from 0.05 rad, in a loop whose
    actuator gets each command `periods` control periods late: it falls without
    prediction (MuJoCo flags the run unstable and resets it) and holds the pole within
    1e-3 rad over the last second with ``delay_periods`` set."""
    import warnings

    from smcsim.adapters.policy import make_policy, run_policy
    from smcsim.plants.cartpole import wrap_angle
    from smcsim.plants.mjcf import build_model, read_cartpole

    model = build_model(track_limit=None, force_limit=None)
    geometry = read_cartpole(model)
    qpos = np.zeros(model.nq)
    qpos[geometry.hinge_qpos] = 0.05 / geometry.angle_sign
    late = periods * round(0.01 / model.opt.timestep)
    final = {}
    for compensate in (False, True):
        policy = make_policy(
            model, "pid-smc", control_period=0.01, delay_periods=periods if compensate else 0
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the uncompensated loop blows up in MuJoCo
            out = run_policy(model, policy, duration=3.0, qpos0=qpos, delay_steps=late)
        # the last second by step (MuJoCo resets an unstable run's time)
        final[compensate] = np.abs(wrap_angle(out["state"][-round(1.0 / model.opt.timestep) :, 1]))
    assert final[False].max() > 0.5
    assert final[True].max() < 1e-3


def test_make_policy_refuses_a_delay_it_cannot_predict():
    from smcsim.adapters.policy import make_policy
    from smcsim.plants.mjcf import build_model

    model = build_model()
    with pytest.raises(ValueError, match="delay_periods needs a control_period"):
        make_policy(model, "pid-smc", delay_periods=2)
    with pytest.raises(ValueError, match=r"delay_periods must be a whole number in \[0, 1000\]"):
        make_policy(model, "pid-smc", control_period=0.01, delay_periods=-1)


def test_the_compiled_cartpole_prediction_is_its_numpy_reference():
    """A full-state law (the LQR) on the cart-pole: per run its own delay, commands in
    flight and state; the one compiled call and the numpy carry agree to rounding."""
    rng = np.random.default_rng(5)
    n = 5
    periods = np.array([0, 1, 2, 4, 6])
    config = sc.load("cartpole-balance", {"delay_periods": 6, "delay_comp": "on"})
    law = sc.build(config, "lqr").controller
    predictor = type(law)(law.law, law.model, periods, law.control_period, law.limits)
    state = predictor.init(n)
    state = state._replace(in_flight=rng.uniform(-8.0, 8.0, state.in_flight.shape))
    x = np.column_stack(
        [rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, (n, 2))]
    )
    fast = predictor._predict_state(x, state)
    slow = predictor._predict_state(x, state, compiled=False)
    assert state.rows is not None
    np.testing.assert_allclose(fast, slow, rtol=1e-11, atol=1e-12)
    np.testing.assert_array_equal(fast[0], x[0])  # no delay: the measured state itself
    assert np.all(np.abs(fast[1:] - x[1:]).max(axis=1) > 1e-4)


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("scenario", ["tank-leak", "vdp-track"])
def test_the_prediction_is_the_nominal_model_integrated_over_the_commands(scenario, compiled):
    """From a measured state, the commands in flight held period by period through the
    nominal model of the plant's own order (the tank's level is first order), integrated
    independently to 1e-10: the prediction is that, to its RK4 step's error."""
    from scipy.integrate import solve_ivp

    config = sc.load(scenario, {"delay_periods": 3, "delay_comp": "on"})
    law = sc.build(config, "pid-smc").controller
    model, period = law.model, law.control_period
    commands = [300.0, 280.0, 320.0] if scenario == "tank-leak" else [2.0, -1.0, 3.0]
    state = law.init(1)._replace(in_flight=np.array([commands]))
    y0, v0 = (20.0, 0.0) if scenario == "tank-leak" else (0.3, -0.2)
    y, v = np.array([y0]), np.array([v0])
    for u in commands:  # the exact answer, period by period
        if model.relative_degree == 1:

            def rate(t, z, u=u):
                f, g = model.affine(t, z[:1], np.zeros(1))
                return [f[0] + g[0] * u]

            y = solve_ivp(rate, (0, period), y, rtol=1e-12, atol=1e-12).y[:, -1]
        else:

            def rate(t, z, u=u):
                f, g = model.affine(t, z[:1], z[1:])
                return [z[1], f[0] + g[0] * u]

            y, v = np.split(
                solve_ivp(rate, (0, period), [*y, *v], rtol=1e-12, atol=1e-12).y[:, -1], 2
            )
    y_p, v_p = law._predict_output(0.0, np.array([y0]), np.array([v0]), state, compiled=compiled)
    assert abs(y_p[0] - y[0]) < 1e-9 * max(1.0, abs(y[0] - y0)) + 1e-9
    if model.relative_degree == 2:
        assert abs(v_p[0] - v[0]) < 1e-8
    assert abs(y_p[0] - y0) > 1e-3  # the commands moved it: the check has something to see


def test_with_a_moving_reference_the_predicted_loop_tracks_as_the_undelayed_one():
    """vdp-track, its sine reference, model = plant and no disturbance: with three periods
    of delay and prediction, the RMSE after 2 s is within 2x of the undelayed loop's (the
    law tracks the reference where its command acts, D periods ahead)."""

    def rmse(overrides):
        config = sc.load("vdp-track", {"dist": "none", **overrides})
        r = sc.run(config, "pid-smc")
        late = r.time >= 2.0
        return float(np.sqrt(np.mean(r.error[0, late] ** 2)))

    assert sc.load("vdp-track")["ref_amp"] != 0.0
    undelayed = rmse({})
    predicted = rmse({"delay_periods": 3, "delay_comp": "on"})
    assert predicted <= 2.0 * undelayed, (predicted, undelayed)
    assert rmse({"delay_periods": 3}) > 100 * undelayed  # the delay alone: far worse


def test_runs_of_different_delays_each_track_their_own_reference_ahead():
    """A batch with per-run delays 0 and 3 and a moving reference: each run of the batch
    is the single run of its own delay (the reference ahead is per run)."""
    base = {"dist": "none", "delay_comp": "on", "duration": 3.0}
    batch = sc.run(
        sc.load("vdp-track", base), "pid-smc", n=2, batch={"delay_periods": np.array([0, 3])}
    )
    for i, delay in enumerate((0, 3)):
        alone = sc.run(sc.load("vdp-track", {**base, "delay_periods": delay}), "pid-smc")
        np.testing.assert_allclose(batch.output[i], alone.output[0], rtol=1e-9, atol=1e-12)
