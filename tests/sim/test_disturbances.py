"""Disturbance means integrate exactly; impulses keep their literal area."""

import numpy as np
import pytest

from smcsim.sim.disturbances import (
    Impulse,
    NoDisturbance,
    Noise,
    Pulse,
    SineDisturbance,
    StepDisturbance,
    Sum,
    columns,
)


@pytest.mark.parametrize("h", [1e-3, 1e-2, 0.0137])
def test_impulse_area_is_literal_at_any_step(h):
    imp = Impulse(area=100.0, time=1.0)
    total = sum(imp.means(k0, h, 10, 1).sum() * h for k0 in range(0, int(2.0 / h), 10))
    assert total == pytest.approx(100.0, rel=1e-12)


def test_paper_impulse_is_area_100_at_time_zero():
    # 1000 delta(10 t) = 100 delta(t)
    d = Impulse(area=1000.0 / 10.0, time=0.0).means(0, 1e-3, 5, 2)
    assert d.shape == (2, 5)
    assert d[0, 0] * 1e-3 == pytest.approx(100.0) and np.all(d[:, 1:] == 0)


def test_pulse_and_step_integrate_exactly():
    h = 1e-3
    pulse = Pulse(area=3.0, time=0.2005, width=0.0333)
    assert pulse.means(0, h, 1000, 1).sum() * h == pytest.approx(3.0, rel=1e-9)
    step = StepDisturbance(amplitude=2.0, time=0.25)
    assert step.means(0, h, 1000, 1).sum() * h == pytest.approx(2.0 * 0.75, rel=1e-9)


def test_sine_means_match_the_integral():
    h = 0.01
    sine = SineDisturbance(amplitude=10.0, omega=1.0)
    means = sine.means(0, h, 700, 1)[0]
    t = np.arange(700) * h
    exact = 10.0 * (np.cos(t) - np.cos(t + h)) / h
    np.testing.assert_allclose(means, exact, rtol=1e-12)
    assert np.sum(means) * h == pytest.approx(10.0 * (1 - np.cos(7.0)), rel=1e-9)


def test_noise_is_seeded_and_independent_of_batch_size():
    a = Noise(std=1.0, seed=3)
    b = Noise(std=1.0, seed=3, streams=np.array([2]))
    a.reset(4)
    b.reset(1)
    np.testing.assert_array_equal(a.means(0, 1e-3, 50, 4)[2], b.means(0, 1e-3, 50, 1)[0])
    assert np.std(a.means(0, 1e-3, 5000, 4)) == pytest.approx(1.0, rel=0.05)


def test_sum_adds_parts():
    d = Sum((StepDisturbance(1.0, 0.0), StepDisturbance(2.0, 0.0)))
    np.testing.assert_allclose(d.means(0, 1e-3, 3, 2), 3.0)


@pytest.mark.parametrize(
    "disturbance",
    [
        NoDisturbance(),
        SineDisturbance(10.0, 1.3),
        SineDisturbance(np.array([[1.0], [2.0], [3.0]]), 1.0),  # per-run amplitude
        StepDisturbance(2.0, 0.004),
        Pulse(3.0, 0.002, 0.005),
        Impulse(5.0, 0.003),
        Noise(1.0, seed=4),
        Sum((SineDisturbance(1.0), StepDisturbance(1.0, 0.001))),
    ],
)
def test_columns_are_the_means_sub_step_major(disturbance):
    disturbance.reset(3)
    means = disturbance.means(7, 1e-3, 20, 3)
    disturbance.reset(3)
    table = columns(disturbance, 7, 1e-3, 20, 3)
    assert table.flags.c_contiguous and table.flags.writeable
    assert table.shape in ((20, 1), (20, 3))
    np.testing.assert_array_equal(np.broadcast_to(table, (20, 3)), means.T)
    shared = isinstance(disturbance, NoDisturbance | SineDisturbance | StepDisturbance)
    if shared and np.ndim(getattr(disturbance, "amplitude", 0.0)) == 0:
        assert table.shape == (20, 1)  # one column for all runs, not n copies


def test_a_repeated_shared_table_is_a_fresh_copy_of_the_same_values():
    # successive calls of a tuning run draw the same table: kept, but never shared
    sine = SineDisturbance(10.0, 1.3)
    first = columns(sine, 0, 1e-3, 50, 4)
    first[:] = 99.0  # the caller's copy is its own
    again = columns(SineDisturbance(10.0, 1.3), 0, 1e-3, 50, 4)
    np.testing.assert_array_equal(again, sine.means(0, 1e-3, 50, 1).T)
    assert again.flags.writeable and not np.shares_memory(first, again)
    again[:] = -1.0
    np.testing.assert_array_equal(columns(sine, 0, 1e-3, 50, 4), sine.means(0, 1e-3, 50, 1).T)
    # another disturbance, step or offset gets its own table
    for other, k0, h in (
        (SineDisturbance(10.0, 1.4), 0, 1e-3),
        (sine, 3, 1e-3),
        (sine, 0, 2e-3),
        (StepDisturbance(10.0, 0.0), 0, 1e-3),
    ):
        np.testing.assert_array_equal(columns(other, k0, h, 50, 4), other.means(k0, h, 50, 1).T)
