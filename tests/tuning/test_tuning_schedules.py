"""MPSO schedules (eq. 16) against values derived by hand (``docs/paper.md``, point 8)."""

import numpy as np
import pytest

from smcsim.tuning import c1_schedule, c2_schedule, inertia_schedule, stability_bound


def test_inertia_falls_from_one_to_about_035_over_90_iterations():
    w = inertia_schedule(np.arange(91), 90)
    assert w[0] == 1.0
    assert w[90] == pytest.approx(2 - (1 + 1 / 180) ** 90)
    assert 0.34 < w[90] < 0.36
    assert np.all(np.diff(w) < 0)


def test_acceleration_schedules():
    assert c1_schedule(0) == 1.0 and c1_schedule(90) == pytest.approx(0.0111, abs=1e-4)
    assert c2_schedule(0) == pytest.approx(1 / 1.05)
    assert c2_schedule(90) == pytest.approx(np.exp(4.5) / (1 + 0.05 * np.exp(4.5)))
    assert 16.3 < c2_schedule(90) < 16.5


def test_late_schedule_is_far_outside_the_stability_region():
    w = inertia_schedule(90, 90)
    bound = stability_bound(w)
    assert bound == pytest.approx(4.0, abs=0.1)
    assert c1_schedule(90) + c2_schedule(90) > 4 * bound


def test_the_bounds_docs_paper_md_quotes_at_the_last_update():
    """A 90-iteration run's last velocity update is at index 88: w = 0.372, where Poli's
    stochastic bound is 4.02 and the deterministic recurrence's 2 (1 + w) is 2.74."""
    w = float(inertia_schedule(88, 90))
    assert w == pytest.approx(0.372, abs=5e-4)
    assert float(stability_bound(w)) == pytest.approx(4.02, abs=5e-3)
    assert 2 * (1 + w) == pytest.approx(2.74, abs=5e-3)
    assert c1_schedule(88) + c2_schedule(88) == pytest.approx(16.07, abs=5e-3)


def test_bad_arguments():
    with pytest.raises(ValueError, match="k_max"):
        inertia_schedule(3, 0)
    with pytest.raises(ValueError, match="iteration index"):
        c1_schedule(-1)
    with pytest.raises(ValueError, match="w must lie"):
        stability_bound(1.0)
