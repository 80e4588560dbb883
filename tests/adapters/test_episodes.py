"""Runs stepped a period at a time from outside, each on its own clock: the engine's run
replayed to the bit, runs restarted while others go on, the bounds of what may vary."""

from __future__ import annotations

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.adapters.episodes import RUNNING, TIME_UP, Episodes
from smcsim.sim.engine import simulate
from smcsim.sim.loops import Delay


@pytest.mark.parametrize(
    ("scenario", "overrides"),
    [
        ("cartpole-swingup", {}),
        ("cartpole-swingup", {"delay_periods": 1, "delay_steps": 3, "true_pole_mass": 0.12}),
        ("cartpole-balance", {"duration": 3.0}),
        ("cartpole-swingup", {"plant": "twin", "delay_periods": 2}),
        ("tank-leak", {"duration": 400.0}),
        ("vdp-track", {"duration": 5.0}),
    ],
)
def test_the_engines_commands_replayed_give_its_run_to_the_bit(scenario, overrides):
    config = sc.load(scenario, overrides)
    setup = sc.build(config, config.scenario.default_controller)
    result = simulate(setup.spec, setup.controller, compiled=False)
    runs = Episodes(config, 1)
    runs.restart(np.array([0]))
    for k in range(result.time.size):
        if runs.step(result.control[:, k])[0] != RUNNING:
            break
    mine = runs.result(0)
    assert mine.status == result.status
    np.testing.assert_array_equal(mine.valid_samples, result.valid_samples)
    n = int(result.valid_samples[0])
    np.testing.assert_array_equal(mine.state[0, :n], result.state[0, :n])
    np.testing.assert_array_equal(mine.applied[0, :n], result.applied[0, :n])
    assert runs.state[0] == TIME_UP


def test_a_restarted_run_starts_afresh_while_the_others_go_on():
    config = sc.load("vdp-track", {"duration": 1.0, "delay_periods": 1})
    bounds = {"true_damping": (0.5, 2.0)}
    both = Episodes(config, 2, bounds, capacity=1)
    alone = Episodes(config, 1, bounds, capacity=1)
    both.restart(np.array([0, 1]), {"true_damping": np.array([1.0, 1.0])})
    alone.restart(np.array([0]), {"true_damping": np.array([1.5])})
    for _ in range(30):
        both.step(np.array([0.3, 0.3]))
    # run 1 restarts with another plant 30 periods in; run 0 goes on undisturbed
    both.restart(np.array([1]), {"true_damping": np.array([1.5])})
    assert both.clock.tolist() == [30, 0]
    for _ in range(40):
        both.step(np.array([0.3, -0.2]))
        alone.step(np.array([-0.2]))
    np.testing.assert_array_equal(both.x[1], alone.x[0])  # its own clock, plant and delay
    assert both.drawn(1) == {"true_damping": 1.5} and both.drawn(0) == {"true_damping": 1.0}


def test_what_may_vary_is_refused_outside_its_bounds_and_names_it():
    config = sc.load("cartpole-swingup")
    with pytest.raises(ValueError, match="duration"):
        Episodes(config, 2, {"duration": (1.0, 2.0)})
    with pytest.raises(ValueError, match="true_pole_mass"):  # MuJoCo's compiler: mass 0
        Episodes(config, 2, {"true_pole_mass": (0.0, 0.2)})
    runs = Episodes(config, 2, {"true_pole_mass": (0.05, 0.2)})
    with pytest.raises(ValueError, match=r"true_pole_mass must lie in \[0.05, 0.2\]"):
        runs.restart(np.array([0]), {"true_pole_mass": np.array([0.3])})
    with pytest.raises(ValueError, match="varied"):
        runs.restart(np.array([0]), {"true_cart_mass": np.array([1.0])})


def test_the_delay_line_keeps_each_runs_clock_and_forgets_a_restarted_runs_commands():
    line = Delay(np.array([10, 10]), nsub=10, capacity=2)
    assert line.push(np.array([0, 0]), np.array([1.0, 2.0])).tolist() == [0.0, 0.0]
    assert line.push(np.array([1, 1]), np.array([3.0, 4.0])).tolist() == [1.0, 2.0]
    line.restart(np.array([1]), np.array([20]))
    # run 0 at its period 2 gets its period-1 command; run 1, restarted, has none in flight
    assert line.push(np.array([2, 0]), np.array([5.0, 6.0])).tolist() == [3.0, 0.0]
    with pytest.raises(ValueError, match="capacity"):
        line.restart(np.array([0]), np.array([40]))
