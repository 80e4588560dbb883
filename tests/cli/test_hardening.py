"""Hardening: a viewer that stays on loopback, files that are whole or absent, clear errors."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, cli_argv, descendants, free_port, listening_addresses, read_until

import smcsim
from smcsim import cli
from smcsim import scenarios as sc
from smcsim.cli import run as cli_run
from smcsim.cli.progress import fraction_callback
from smcsim.control.controllers import build_controller
from smcsim.io import atomic_write_json
from smcsim.plants.cartpole import CartPoleNominal, CartPoleParams
from smcsim.plants.mjcf import build_model

# ----------------------------------------------------------------------------- serving


@pytest.fixture
def served(tmp_path):
    """``smcsim run vdp-track --serve --rrd`` on free ports, running until the test ends."""
    grpc, web = free_port(), free_port()
    rrd = tmp_path / "served.rrd"
    argv = cli_argv(
        "run",
        "vdp-track",
        "--set",
        "duration=2",
        "--serve",
        "--rrd",
        str(rrd),
        "--port",
        str(grpc),
        "--web-port",
        str(web),
    )
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = read_until(proc, "serving")
    yield proc, grpc, web, rrd, line
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def test_serve_listens_on_loopback_only(served):
    proc, grpc, web, _, line = served
    assert f"http://127.0.0.1:{web}/" in line
    sockets = listening_addresses(descendants(proc.pid))
    assert {port for _, port in sockets} >= {grpc, web}
    wildcard = [(a, p) for a, p in sockets if a in ("0.0.0.0", "::")]
    assert not wildcard, f"listening on every interface: {wildcard}"
    assert all(a in ("127.0.0.1", "::1") for a, _ in sockets), sockets


def test_serve_child_ends_with_the_run(served):
    proc, grpc, _, _, _ = served
    family = descendants(proc.pid)
    assert len(family) >= 2  # the rerun child
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 0
    time.sleep(0.5)
    alive = [p for p in family if Path(f"/proc/{p}").exists()]
    assert not alive
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", grpc))  # the port is free again


def test_serve_and_rrd_together_write_the_whole_trace(served):
    from rerun.chunk import RrdReader

    _, _, _, rrd, _ = served
    nt = round(2 / 0.01)
    times = set()
    for chunk in RrdReader(str(rrd)).stream().to_chunks():
        if chunk.entity_path == "/states/pid-smc/output":
            rb = chunk.to_record_batch()
            if "sim_time" in rb.schema.names:
                times.update(rb.column("sim_time").to_pylist())
    assert len(times) == nt


def test_a_second_serve_on_a_taken_port_is_a_one_line_error(served, capsys):
    _, grpc, _, _, _ = served
    code = cli.main(
        [
            "run",
            "vdp-track",
            "--set",
            "duration=1",
            "--serve",
            "--port",
            str(grpc),
            "--web-port",
            str(free_port()),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert f"port {grpc}" in err and "in use" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_bind_to_an_unknown_address_is_a_one_line_error(capsys):
    code = cli.main(
        ["run", "vdp-track", "--set", "duration=1", "--serve", "--bind", "no.such.host.invalid"]
    )
    err = capsys.readouterr().err
    assert code == 2 and "--bind" in err and len(err.strip().splitlines()) == 1


# ----------------------------------------------------------------------------- files


@pytest.fixture
def no_simulation(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a simulation started before the outputs were checked")

    monkeypatch.setattr(cli_run, "simulate", refuse)


@pytest.mark.parametrize("option", ["--json", "--rrd"])
@pytest.mark.parametrize("where", ["missing folder", "directory"])
def test_bad_output_paths_are_refused_before_any_run(
    option, where, tmp_path, capsys, no_simulation
):
    path = tmp_path / "nope" / "x.out" if where == "missing folder" else tmp_path
    code = cli.main(["run", "vdp-track", option, str(path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"smcsim: error: {option} ")
    assert len(err.strip().splitlines()) == 1
    assert "tmp" not in err.replace(str(tmp_path), "") and "Errno" not in err
    assert list(tmp_path.iterdir()) == []


def test_an_error_after_the_run_leaves_no_partial_rrd(tmp_path, capsys):
    rrd = tmp_path / "x.rrd"
    code = cli.main(
        [
            "run",
            "vdp-track",
            "--set",
            "duration=1",
            "--rrd",
            str(rrd),
            "--json",
            str(tmp_path / "missing" / "x.json"),
        ]
    )
    assert code == 2
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_run_keeps_the_previous_recording(tmp_path, monkeypatch, capsys):
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"previous recording")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_run, "atomic_write_json", interrupted)
    code = cli.main(
        [
            "run",
            "vdp-track",
            "--set",
            "duration=1",
            "--rrd",
            str(rrd),
            "--json",
            str(tmp_path / "x.json"),
        ]
    )
    assert code == 130
    assert rrd.read_bytes() == b"previous recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.rrd"]


def test_a_killed_process_keeps_the_previous_recording(tmp_path):
    """SIGINT and SIGTERM to a real process mid-run: the old file stays, no temp remains."""
    warm = subprocess.run(cli_argv("run", "cartpole-balance", "--set", "duration=0.1"), timeout=300)
    assert warm.returncode == 0  # compiled and cached: the signal lands in the simulation
    for sig in (signal.SIGINT, signal.SIGTERM):
        rrd = tmp_path / "x.rrd"
        rrd.write_bytes(b"previous recording")
        proc = subprocess.Popen(
            cli_argv("run", "cartpole-balance", "--set", "duration=300", "--rrd", str(rrd)),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob(".x.rrd.*.tmp")) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # well inside the simulation
        proc.send_signal(sig)
        assert proc.wait(timeout=60) == 130, proc.stderr.read()
        assert rrd.read_bytes() == b"previous recording"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["x.rrd"]


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_new_files_respect_the_umask(umask, tmp_path):
    old = os.umask(umask)
    try:
        path = atomic_write_json(tmp_path / "a.json", {"a": 1})
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_an_existing_file_keeps_its_mode_and_a_symlink_is_written_through(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("{}")
    target.chmod(0o640)
    link = tmp_path / "link.json"
    link.symlink_to(target)
    atomic_write_json(link, {"b": 2})
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert json.loads(target.read_text()) == {"b": 2}
    assert stat.S_IMODE(target.stat().st_mode) == 0o640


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


# ----------------------------------------------------------------------------- the CLI


def test_set_takes_several_pairs(tmp_path, capsys):
    path = tmp_path / "r.json"
    assert (
        cli.main(
            [
                "run",
                "vdp-track",
                "--set",
                "duration=1",
                "kp=90",
                "--set",
                "ki=7",
                "--json",
                str(path),
            ]
        )
        == 0
    )
    params = json.loads(path.read_text())["parameters"]
    assert (params["duration"], params["kp"], params["ki"]) == (1.0, 90.0, 7.0)


def test_the_public_metrics_are_the_clis(tmp_path, capsys):
    path = tmp_path / "r.json"
    assert cli.main(["run", "cartpole-swingup", "--set", "duration=4", "--json", str(path)]) in (
        0,
        1,
    )
    printed = json.loads(path.read_text())["metrics"]
    config = smcsim.load("cartpole-swingup", {"duration": 4})
    mine = smcsim.scenario_metrics(config, smcsim.run(config))
    assert printed.keys() == mine.keys() and "success" in mine
    for key, value in mine.items():
        if isinstance(value, float):
            assert printed[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        else:
            assert printed[key] == value, key


def test_make_policy_and_run_policy_are_top_level():
    model = build_model(track_limit=1.5, force_limit=10.0)
    policy = smcsim.make_policy(model, "pid-smc", control_period=0.01)
    trace = smcsim.run_policy(model, policy, duration=0.1, qpos0=[0.0, 0.1])
    assert trace["state"].shape == (100, 4)


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"smcsim {smcsim.__version__}"
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    top = capsys.readouterr().out
    assert "``" not in top and ":func:" not in top
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    helptext = "".join(capsys.readouterr().out.split())  # argparse wraps at hyphens
    for name in sc.SCENARIOS:
        assert name in helptext


def test_run_prints_units_and_only_the_metrics_that_apply(capsys):
    assert cli.main(["run", "tank-leak", "--set", "duration=300"]) == 0
    out = capsys.readouterr().out
    assert "max_abs_cart_position_m" not in out and "null" not in out
    assert "L/h" in out and "cm^2 s" in out
    assert cli.main(["run", "vdp-track", "--set", "duration=2", "--controller", "pid"]) == 0
    out = capsys.readouterr().out
    for key in ("rise_time_s", "settling_time_s", "reaching_time_s", "max_abs_cart_position_m"):
        assert key not in out


def test_compare_prints_units_and_never(capsys):
    assert cli.main(["compare", "cartpole-balance", "--set", "duration=2"]) == 0
    out = capsys.readouterr().out
    assert "settling_time_s (s)" in out and "ise (rad^2 s)" in out and "control_tv (N)" in out
    assert "never" in out and "null" not in out


def test_a_compare_warning_names_the_controller(capsys):
    # capturing alone and never giving up, pid-smc-eq runs off the track
    settings = ["duration=6", "swing_capture=law", "swing_capture_brake=0"]
    cli.main(["compare", "cartpole-swingup", "--set", *settings])
    err = capsys.readouterr().err
    warned = [ln for ln in err.splitlines() if ln.startswith("warning:")]
    assert warned, err
    assert all(ln.startswith("warning: swingup+") for ln in warned)


def test_unknown_gains_and_switching_are_refused():
    model = CartPoleNominal(CartPoleParams(1.0, 0.1, 0.006, 0.3))
    gains = {"kp": 105.0, "ki": 4.0, "kd": 0.8, "k": 35.0, "ksc": 1.5, "alpha": 0.5, "phi": 0.5}
    with pytest.raises(ValueError, match=r"unknown gain 'kpp'; valid keys: kp, ki, kd"):
        build_controller(
            "pid-smc",
            model=model,
            gains={**gains, "kpp": 1.0},
            control_period=0.01,
            input_sign=-1.0,
        )
    with pytest.raises(ValueError, match=r"switching must be one of sat, sign, got 'tanh'"):
        build_controller(
            "pid-smc",
            model=model,
            gains={**gains, "switching": "tanh"},
            control_period=0.01,
            input_sign=-1.0,
        )
    with pytest.raises(ValueError, match=r"gains for pid-smc lack k, ksc"):
        partial = {"kp": 1.0, "ki": 1.0, "kd": 1.0, "alpha": 0.5, "phi": 0.5}
        build_controller(
            "pid-smc", model=model, gains=partial, control_period=0.01, input_sign=-1.0
        )
    with pytest.raises(ValueError, match=r"unknown gain 'Kp'"):
        smcsim.make_policy(build_model(), "pid-smc", gains={"Kp": 100.0})


def test_a_bug_is_not_reported_as_a_user_error(monkeypatch):
    def buggy(*args, **kwargs):
        raise KeyError("internal")

    monkeypatch.setattr(sc, "build", buggy)
    with pytest.raises(KeyError):
        cli.main(["run", "vdp-track"])


def test_progress_is_a_tqdm_bar_on_a_terminal_and_quiet_otherwise(capsys):
    with fraction_callback("demo", disable=False) as report:
        for k in range(1, 5):
            report(k / 4)
    err = capsys.readouterr().err
    assert "demo" in err and "100%" in err
    with fraction_callback("demo") as report:  # stderr is not a terminal here
        report(1.0)
    assert capsys.readouterr().err == ""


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


def test_initial_states_out_of_range_are_refused_before_any_run():
    with pytest.raises(ValueError, match=r"theta0 must lie in \[-100, 100\]"):
        sc.load("cartpole-balance", {"theta0": 1e308})
    with pytest.raises(ValueError, match=r"x10 must lie in \[-100, 100\]"):
        sc.build(sc.load("vdp-track"), "pid-smc", n=2, batch={"x10": np.array([0.0, 1e9])})
