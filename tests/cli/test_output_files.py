"""Output files are whole or absent: bad paths refused before any run, no partial
recording after an error, Ctrl-C or a kill, new files made as the umask says."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import time

import pytest
from helpers import cli_argv

from smcsim import cli
from smcsim.cli import run as cli_run
from smcsim.io import atomic_write_json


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
