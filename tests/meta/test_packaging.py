"""Packaging: the wheel holds every package and the licence; the public names are top
level."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile

from helpers import ROOT

import smcsim
from smcsim.plants.mjcf import build_model


def test_make_policy_and_run_policy_are_top_level():
    model = build_model(track_limit=1.5, force_limit=10.0)
    policy = smcsim.make_policy(model, "pid-smc", control_period=0.01)
    trace = smcsim.run_policy(model, policy, duration=0.1, qpos0=[0.0, 0.1])
    assert trace["state"].shape == (100, 4)


def test_license_ships_in_the_wheel(tmp_path):
    text = (ROOT / "LICENSE").read_text()
    assert "Apache License" in text and "Version 2.0" in text
    source = tmp_path / "src"  # a clean copy: no stale build/ folder to borrow files from
    skip = ("build", ".venv", "venv", ".git", "__pycache__", "*.egg-info", ".pytest_cache")
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(*skip))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(source),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    (wheel,) = tmp_path.glob("smcsim-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names), names
    # every package of the source tree is in the wheel
    for init in ROOT.glob("smcsim/**/__init__.py"):
        assert str(init.relative_to(ROOT)) in names, init
    for folder in ("models", "viz", "tuning"):
        assert f"smcsim/{folder}/__init__.py" in names
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    assert "License-Expression: Apache-2.0" in zipfile.ZipFile(wheel).read(meta).decode()
