"""The command line: tables, JSON contract, one-line errors."""

import json
import subprocess
import sys

import pytest

from smcsim.cli import main
from smcsim.sim.metrics import METRIC_KEYS


def test_list_names_scenarios_and_controllers(capsys):
    assert main(["list", "--params", "vdp-track"]) == 0
    out = capsys.readouterr().out
    for name in ("cartpole-balance", "tank-leak", "vdp-track", "pid-smc-eq", "ref_amp"):
        assert name in out


def test_run_prints_metrics_and_writes_json(tmp_path, capsys):
    path = tmp_path / "out.json"
    code = main(["run", "vdp-track", "--set", "duration=2", "--set", "kp=90", "--json", str(path)])
    assert code == 0
    out = capsys.readouterr().out
    assert "status ok" in out and "rmse" in out
    data = json.loads(path.read_text())
    assert data["scenario"] == "vdp-track" and data["controller"] == "pid-smc"
    assert data["parameters"]["kp"] == 90.0 and data["status"] == "ok"
    final = ("final_error_ptp", "final_mean_abs_u", "final_max_abs_error", "success")
    assert tuple(data["metrics"]) == (*METRIC_KEYS, *final)
    assert data["metrics"]["rise_time_s"] is None  # sinusoidal reference: not applicable
    assert not list(tmp_path.glob(".*.tmp"))


def test_compare_shows_the_paper_beside_ours(tmp_path, capsys):
    path = tmp_path / "cmp.json"
    assert main(["compare", "cartpole-balance", "--set", "duration=1", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "paper rise_time_s" in out and "0.35" in out
    data = json.loads(path.read_text())
    ours = {"smc (super-twisting)", "pid-smc (super-twisting)", "pid-smc (discrete)"}
    assert set(data["controllers"]) == {"pid", "smc", "pid-smc-eq", "pid-smc", "lqr", *ours}
    assert all(data["controllers"][label]["paper"] is None for label in ours)
    assert data["controllers"]["lqr"]["paper"] is None  # ours: the paper has no LQR
    assert data["controllers"]["pid-smc"]["paper"]["settling_time_s"] == 0.02


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "nope"], "unknown scenario 'nope'"),
        (["run", "vdp-track", "--controller", "mpc"], "unknown controller 'mpc'"),
        (["run", "vdp-track", "--set", "kd=0"], "kd must lie in"),
        (["run", "vdp-track", "--set", "kd"], "--set expects key=value"),
        (
            ["run", "vdp-track", "--set", "duration=1", "--json", "/nonexistent/dir/x.json"],
            "does not exist",
        ),
    ],
)
def test_errors_are_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_entry_point_error_has_no_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "smcsim.cli", "run", "vdp-track", "--set", "alpha=9"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "alpha must lie in [0, 2]" in proc.stderr and "Traceback" not in proc.stderr
