"""Success is judged after the scenario's transient: a window that would reach into it is
clipped, with a note; one that cannot fit is not judged (run) or refused (studies)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smcsim import cli
from smcsim import scenarios as sc


def _judged(name: str, overrides: dict) -> tuple[dict, float]:
    config = sc.load(name, overrides)
    result = sc.run(config, config.scenario.default_controller)
    return sc.scenario_metrics(config, result), result


def test_a_short_tracking_run_is_judged_after_its_transient(capsys):
    metrics, result = _judged("vdp-track", {"duration": 5.0})
    t, err = result.time, np.abs(result.error[0])
    after = (t >= 2.0 - 1e-9) & (t < 5.0 - 1e-9)  # transient 2 s, window 5 s clipped
    assert metrics["final_max_abs_error"] == pytest.approx(err[after].max())
    assert err[t < 0.5].max() > metrics["final_max_abs_error"]  # the start, not judged
    assert metrics["success"] is True and metrics["rmse"] < 0.01
    assert cli.main(["run", "vdp-track", "--set", "duration=5"]) == 0
    captured = capsys.readouterr()
    assert "success                           yes" in captured.out
    assert "success judged over t in [2, 5) s: success_window 5 s clipped" in captured.err


def test_a_window_that_fits_is_the_last_success_window_seconds(capsys):
    metrics, result = _judged("vdp-track", {})
    t, err = result.time, np.abs(result.error[0])
    last = t >= t[-1] + result.control_period - 5.0 - 1e-9
    assert metrics["final_max_abs_error"] == pytest.approx(err[last].max())
    assert sc.success_note(sc.load("vdp-track")) is None


def test_a_run_that_ends_within_its_transient_is_not_judged(tmp_path, capsys):
    metrics, _ = _judged("vdp-track", {"duration": 2.0})
    assert metrics["success"] is None and metrics["final_max_abs_error"] is None
    out = tmp_path / "run.json"
    assert cli.main(["run", "vdp-track", "--set", "duration=2", "--json", str(out)]) == 0
    captured = capsys.readouterr()
    assert "success                           n/a" in captured.out
    assert "success is not judged: the run (duration 2 s) ends within the transient" in (
        captured.err
    )
    data = json.loads(out.read_text())
    assert data["metrics"]["success"] is None and "not judged" in data["success_note"]


def test_a_study_whose_runs_cannot_be_judged_is_refused(capsys):
    args = ["robust", "vdp-track", "--set", "duration=2", "--vary", "true_damping=1:2:2"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "a study measures success: success is not judged" in err
    assert len(err.strip().splitlines()) == 1


def test_a_set_point_that_ends_within_the_transient_is_not_judged():
    # tank: transient 100 s, window 100 s; the 20 cm set point (from 15 cm) ends at 50 s
    overrides = {"level0": 15.0, "ref_levels": "20,30", "ref_times": "0,50", "duration": 300.0}
    metrics, result = _judged("tank-leak", overrides)
    t, err = result.time, np.abs(result.error[0])
    judged = (t >= 200.0 - 1e-9) & (t < 300.0 - 1e-9)
    assert metrics["final_max_abs_error"] == pytest.approx(err[judged].max())
    assert err[(t >= 0) & (t < 50)].max() > metrics["final_max_abs_error"]


def test_the_swingup_keeps_its_own_final_window():
    """Its transient is the swing-up, timed on its own: the last 2 s are judged as set."""
    config = sc.load("cartpole-swingup", {"duration": 5.0})
    assert sc.success_note(config) is None
    metrics, result = _judged("cartpole-swingup", {"duration": 5.0})
    t = result.time
    theta = np.abs(np.angle(np.exp(1j * result.state_of("theta_rad")[0])))
    last = t >= t[-1] - 2.0 + 0.5 * result.control_period  # inside the 8 s transient
    assert metrics["final_max_abs_theta_rad"] == pytest.approx(theta[last].max())
    assert metrics["swingup_time_s"] < 3.0
