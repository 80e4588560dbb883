"""MuJoCo's warnings reach the result and the command's output, not a MUJOCO_LOG.TXT in
the working directory; the analytic plants never load MuJoCo."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from helpers import ROOT, cli_argv

import smcsim
from smcsim import scenarios as sc


def test_mujoco_warnings_reach_the_result_not_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = sc.load(
        "cartpole-balance", {"dist": "impulse", "dist_amp": 1e6, "dist_time": 0.0, "duration": 0.5}
    )
    result = sc.run(config)
    assert result.status[0] == smcsim.Status.DIVERGED
    assert any("unstable" in w for w in result.warnings)
    assert result.run(0).warnings == result.warnings
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_the_cli_reports_mujoco_warnings(tmp_path):
    proc = subprocess.run(
        cli_argv(
            "run",
            "cartpole-balance",
            "--set",
            "dist=impulse",
            "dist_amp=1e6",
            "dist_time=0",
            "duration=0.5",
            "--json",
            "w.json",
        ),
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    assert "warning: pid-smc: MuJoCo: Nan, Inf or huge value" in proc.stderr
    assert json.loads((tmp_path / "w.json").read_text())["warnings"]
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


ANALYTIC_ONLY = """
import sys
import smcsim
from smcsim.cli import main
assert {"cartpole-balance", "cartpole-swingup"} <= set(smcsim.SCENARIOS)
smcsim.run(smcsim.load("vdp-track", {"duration": 0.5}))
main(["run", "tank-leak", "--set", "duration=20"])
print(sorted(m for m in ("mujoco", "dm_control", "smcsim.adapters.policy") if m in sys.modules))
"""


OUTSIDE_A_RUN = """
import sys, warnings
import smcsim
assert "mujoco" not in sys.modules
from smcsim.plants.mjcf import build_model
import mujoco
model = build_model()
data = mujoco.MjData(model)
data.qvel[:] = 1e30
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    mujoco.mj_step(model, data)
print([str(w.message) for w in caught if w.category.__name__ == "MujocoWarning"])
"""


def test_the_analytic_plants_run_without_loading_mujoco(tmp_path):
    # every scenario is listed, but MuJoCo loads only with a MuJoCo model
    proc = subprocess.run(
        [sys.executable, "-c", ANALYTIC_ONLY],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"


def test_mujoco_warnings_outside_a_run_are_python_warnings_once_smcsim_loads_it(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", OUTSIDE_A_RUN],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Nan, Inf or huge value" in proc.stdout
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_no_mujoco_log_is_committed():
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True).stdout
    if not tracked:
        pytest.skip("not a git checkout")
    assert "MUJOCO_LOG.TXT" not in tracked.split()
    assert "MUJOCO_LOG.TXT" in (ROOT / ".gitignore").read_text().split()
