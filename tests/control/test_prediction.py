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
    # the command of period k acts from k + D: it is the undelayed loop's command there
    np.testing.assert_allclose(late.applied[0, :n], early.applied[0], rtol=1e-6, atol=1e-6)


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
