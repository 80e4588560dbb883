"""No temporary file outlives an interrupted command: Ctrl-C at several moments of a real
process, a write interrupted inside its commit, and a killed process's leftovers removed
by the next write to the same target."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from helpers import cli_argv

from smcsim import io as sio


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def _interrupt_when(argv: list[str], cwd: Path, ready: Path, delay: float) -> tuple[int, str]:
    """Start ``argv`` in ``cwd``, send SIGINT ``delay`` s after ``ready`` first exists; its
    exit status and stderr."""
    proc = subprocess.Popen(
        argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while not ready.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


# the checkpoint is rewritten every iteration (a few ms each), so a Ctrl-C at these moments
# lands inside writes as well as between them
DELAYS = (0.0, 0.013, 0.031, 0.057, 0.089, 0.15)


@pytest.mark.parametrize("delay", DELAYS)
def test_ctrl_c_during_tuning_leaves_no_temporary_checkpoint(tmp_path, delay):
    ck = tmp_path / "c.npz"
    argv = cli_argv(
        "tune", "vdp-track", "--particles", "10", "--iters", "200", "--checkpoint", str(ck)
    )
    code, err = _interrupt_when(argv, tmp_path, ck, delay)
    if code == 0:
        pytest.skip("the run ended before the interrupt")
    assert code == 130, err
    assert "smcsim: interrupted" in err
    assert _temporaries(tmp_path) == []


@pytest.mark.parametrize("delay", (0.0, 0.05, 0.2))
def test_ctrl_c_during_a_study_leaves_no_temporary_csv(tmp_path, delay):
    csv = tmp_path / "s.csv"
    argv = cli_argv(
        "robust",
        "vdp-track",
        "--vary",
        "true_damping=*0.5:2",
        "noise_x1=0:1e-3",
        "--samples",
        "3000",
        "--chunk",
        "50",
        "--csv",
        str(csv),
    )
    code, err = _interrupt_when(argv, tmp_path, csv, delay)
    if code == 0:
        pytest.skip("the study ended before the interrupt")
    assert code == 130, err
    assert _temporaries(tmp_path) == []


def test_an_interrupt_inside_commit_removes_the_temporary_file(tmp_path, monkeypatch):
    target = tmp_path / "out.json"
    target.write_text("old")
    out = sio.AtomicFile(target, "--json")
    out.tmp.write_text("new")

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(sio.os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        out.commit()
    assert _temporaries(tmp_path) == []
    assert target.read_text() == "old"
    assert out.tmp not in sio.PENDING


def test_discard_pending_removes_a_write_that_never_finished(tmp_path):
    out = sio.AtomicFile(tmp_path / "a.csv", "--csv")
    assert out.tmp in sio.PENDING and out.tmp.exists()
    sio.discard_pending()
    assert not out.tmp.exists() and not sio.PENDING


def test_a_killed_process_leftover_is_removed_by_the_next_writer(tmp_path):
    target = tmp_path / "c.npz"
    dead = subprocess.Popen(["true"])
    dead.wait()  # a process id that no longer runs
    stale = tmp_path / f".c.npz.{dead.pid}.abc123.tmp"
    stale.write_bytes(b"partial")
    alive = tmp_path / f".c.npz.{os.getppid()}.def456.tmp"  # a running writer's file stays
    alive.write_bytes(b"in progress")
    other = tmp_path / f".d.npz.{dead.pid}.abc123.tmp"  # another target's file stays
    other.write_bytes(b"")
    sio.atomic_write_bytes(target, b"whole")
    assert target.read_bytes() == b"whole"
    assert _temporaries(tmp_path) == sorted([alive.name, other.name])


def test_a_killed_tuning_run_leftover_is_gone_after_resume(tmp_path):
    """SIGKILL mid-write cannot clean up; the resumed run removes what it left."""
    ck = tmp_path / "c.npz"
    dead = subprocess.Popen(["true"])
    dead.wait()
    (tmp_path / f".c.npz.{dead.pid}.zz9.tmp").write_bytes(b"partial")
    argv = cli_argv(
        "tune", "vdp-track", "--particles", "4", "--iters", "2", "--checkpoint", str(ck)
    )
    subprocess.run([*argv, "--resume"], cwd=tmp_path, check=True, capture_output=True)
    assert ck.exists() and _temporaries(tmp_path) == []


def test_an_error_raised_while_a_ctrl_c_unwinds_is_the_interrupt(monkeypatch, capsys):
    # zipfile meeting a Ctrl-C inside numpy.savez (a tuning checkpoint) raises "Can't close
    # the ZIP file while there is an open writing handle" with the interrupt as its
    # context; a handler other than the command's (a library's, Python's default) may
    # have raised that interrupt, so the chain says so, not the record of one
    from smcsim import cli
    from smcsim.interrupt import Interrupt

    def interrupted_inside_a_write(args):
        try:
            raise KeyboardInterrupt
        finally:
            raise ValueError("Can't close the ZIP file while there is an open writing handle")

    monkeypatch.setattr(cli.commands, "cmd_run", interrupted_inside_a_write)
    monkeypatch.setattr(Interrupt, "seen", False)
    assert cli.main(["run", "vdp-track"]) == 130
    assert capsys.readouterr().err == "smcsim: interrupted\n"
