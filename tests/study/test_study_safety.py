"""A study loses nothing and refuses what it cannot honour: an existing CSV stays as it
was until the first chunk's rows exist, a resume never takes over another file, workers
end with a killed parent, a local Dask cluster listens on nothing but its own ports, and
every size and range is checked before work starts."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import descendants, free_port, listening_addresses

from smcsim import cli
from smcsim.study import Study, run_study
from smcsim.study import runner as study_runner

VDP = ["robust", "vdp-track", "--set", "duration=3", "--vary", "true_damping=*0.5:2"]


def _robust(*args: str) -> list[str]:
    return [sys.executable, "-m", "smcsim", *VDP, *args]


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, bytes, bytes]:
    """A complete study's CSV and its definition, as bytes to compare against."""
    path = tmp_path_factory.mktemp("study") / "study.csv"
    assert cli.main([*VDP, "--samples", "6", "--chunk", "3", "--csv", str(path)]) == 0
    return path, path.read_bytes(), Path(f"{path}.study.json").read_bytes()


def _copy(finished, folder: Path, name: str = "study.csv") -> Path:
    _, rows, definition = finished
    target = folder / name
    target.write_bytes(rows)
    Path(f"{target}.study.json").write_bytes(definition)
    return target


def _unchanged(path: Path, finished) -> bool:
    _, rows, definition = finished
    return path.read_bytes() == rows and Path(f"{path}.study.json").read_bytes() == definition


def test_an_unreachable_scheduler_fails_fast_and_leaves_the_csv_as_it_was(tmp_path, finished):
    path = _copy(finished, tmp_path)
    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    start = time.monotonic()
    proc = subprocess.run(
        _robust("--samples", "6", "--csv", str(path), "--scheduler", address),
        capture_output=True,
        text=True,
        timeout=60,
    )
    took = time.monotonic() - start
    assert proc.returncode == 2
    assert took < 10.0, f"the default connect timeout took {took:.1f} s"
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and address in err[0] and "--connect-timeout" in err[0], err
    assert _unchanged(path, finished)


def test_connect_timeout_is_checked_and_named():
    with pytest.raises(ValueError, match=r"--connect-timeout must lie in \(0, 3600\]"):
        run_study(Study("vdp-track", {"duration": 3.0}, ("pid-smc",)), connect_timeout=0)


def test_a_study_that_fails_before_its_first_chunk_leaves_the_csv(tmp_path, finished, monkeypatch):
    path = _copy(finished, tmp_path)

    def fail(*args, **kwargs):
        raise RuntimeError("the first task failed")

    monkeypatch.setattr(study_runner, "run_task", fail)
    with pytest.raises(RuntimeError, match="first task"):
        run_study(
            Study("vdp-track", {"duration": 3.0}, ("pid",), ("true_damping=*0.5:2",), 4),
            csv=str(path),
        )
    assert _unchanged(path, finished)


@pytest.mark.parametrize(
    "damage",
    ["no definition", "unreadable definition", "another header", "not text"],
)
def test_resume_refuses_a_file_that_is_not_this_studys_csv(tmp_path, finished, damage, capsys):
    path = _copy(finished, tmp_path)
    meta = Path(f"{path}.study.json")
    if damage == "no definition":
        meta.unlink()
    elif damage == "unreadable definition":
        meta.write_text("{not json")
    elif damage == "another header":
        path.write_text("a,b\n1,2\n")
    else:
        path.write_bytes(b"\xff\xfe\x00garbage")
    before = path.read_bytes(), meta.read_bytes() if meta.exists() else None
    code = cli.main([*VDP, "--samples", "6", "--chunk", "3", "--csv", str(path), "--resume"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and str(path.name) in err[0], err
    assert (path.read_bytes(), meta.read_bytes() if meta.exists() else None) == before


def test_resume_without_a_file_says_it_starts_afresh(tmp_path, finished, capsys):
    path = tmp_path / "new.csv"
    code = cli.main([*VDP, "--samples", "6", "--chunk", "3", "--csv", str(path), "--resume"])
    err = capsys.readouterr().err
    assert code == 0
    assert "does not exist yet; starting the study afresh" in err
    assert path.read_bytes() == finished[1]


def test_local_workers_end_with_a_killed_parent():
    proc = subprocess.Popen(
        _robust("--samples", "400", "--chunk", "5", "--workers", "2", "--set", "duration=200"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        family: set[int] = set()
        while time.monotonic() < deadline:  # both workers and the resource tracker
            family = descendants(proc.pid) - {proc.pid}
            if len(family) >= 3:
                break
            time.sleep(0.1)
        assert len(family) >= 3, "the workers did not start"
        time.sleep(1.0)  # the workers are running tasks
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 15
    alive = set(family)
    while alive and time.monotonic() < deadline:
        alive = {p for p in alive if _running(p)}
        time.sleep(0.1)
    assert not alive, f"still running after the parent was killed: {alive}"


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _stray_listeners(cluster, before: set) -> set:
    """Listening sockets the cluster opened beyond its scheduler's, nannies' and workers'
    communication ports on 127.0.0.1 (an HTTP endpoint, or anything on another address)."""
    own = {cluster.scheduler_address}
    for address, worker in cluster.scheduler_info["workers"].items():
        own |= {address, worker["nanny"]}
    expected = {("127.0.0.1", int(a.rsplit(":", 1)[1])) for a in own}
    opened = set(listening_addresses(descendants(os.getpid()))) - before
    assert len(expected) == 5, expected  # scheduler, two nannies, two workers
    return opened ^ expected


def test_dask_local_listens_only_on_its_own_ports_on_loopback(tmp_path, finished, monkeypatch):
    from smcsim.study import cluster as quiet

    checked = []
    original = quiet.local_cluster

    def start(workers: int):
        before = set(listening_addresses(descendants(os.getpid())))
        cluster = original(workers)
        deadline = time.monotonic() + 30
        while len(cluster.scheduler_info["workers"]) < workers and time.monotonic() < deadline:
            time.sleep(0.05)
        checked.append(_stray_listeners(cluster, before))
        return cluster

    monkeypatch.setattr(quiet, "local_cluster", start)
    path = tmp_path / "dask.csv"
    args = ["--samples", "6", "--chunk", "3", "--csv", str(path), "--dask-local", "2"]
    assert cli.main([*VDP, *args]) == 0
    assert checked == [set()], f"listeners beyond the cluster's own: {checked}"
    assert path.read_bytes() == finished[1]  # the same rows as in this process


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--threads", "0", r"--threads must be a whole number in \[1, 1024\], got 0"),
        ("--workers", "100000", r"--workers must be a whole number in \[1, 256\]"),
        ("--workers", "0", r"--workers must be a whole number in \[1, 256\]"),
        ("--dask-local", "1000", r"--dask-local must be a whole number in \[1, 256\]"),
        ("--chunk", "0", r"--chunk must be a whole number in \[1, 100000\]"),
        ("--samples", "0", r"--samples must be a whole number in \[1, 1000000\]"),
        ("--samples", "2000000", r"--samples must be a whole number in \[1, 1000000\]"),
    ],
)
def test_every_study_size_has_a_range(option, value, message, capsys, tmp_path):
    args = [*VDP, "--samples", "4", option, value, "--csv", str(tmp_path / "s.csv")]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not (tmp_path / "s.csv").exists()


def test_a_grid_too_large_for_memory_is_refused_before_it_runs(capsys):
    code = cli.main(
        [
            *VDP[:4],
            "--controller",
            "pid",
            "smc",
            "--vary",
            "true_damping=0.5:2:1000",
            "x10=-0.1:0.1:1000",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "1000000 samples x 2 controllers = 2000000 result rows" in err, err


def test_more_workers_than_tasks_says_how_many_run(capsys):
    code = cli.main([*VDP, "--samples", "4", "--chunk", "2", "--workers", "8"])
    out = capsys.readouterr().out
    assert code == 0
    assert "on 2 local processes (--workers 8, but only 2 tasks)" in out, out


@pytest.mark.parametrize("spec", ["2:1", "2:1:5", "*2:0.5"])
def test_an_inverted_range_is_refused(spec, capsys):
    code = cli.main([*VDP[:4], "--vary", f"true_damping={spec}", "--samples", "4"])
    err = capsys.readouterr().err
    assert code == 2 and "lo must not exceed hi" in err, err


def test_plot_is_checked_before_the_study_runs(monkeypatch, tmp_path, capsys):
    def refuse(*args, **kwargs):
        raise AssertionError("the study ran before --plot was checked")

    monkeypatch.setattr(study_runner, "run_task", refuse)
    png = str(tmp_path / "map.png")
    grid = [*VDP[:4], "--vary", "true_damping=1:2:3", "--plot", png]
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # as if it were not installed
    assert cli.main(grid) == 2
    assert "--plot needs matplotlib: pip install 'smcsim[plots]'" in capsys.readouterr().err
    monkeypatch.delitem(sys.modules, "matplotlib")
    assert cli.main([*VDP, "--samples", "4", "--plot", png]) == 2
    assert "one or two grid or list axes, this one has 0" in capsys.readouterr().err
