"""Tuning refuses what it cannot honour before it starts: an unreadable checkpoint, a size
out of range or a population too large for memory; and it reports held-out failures as
counts, never as a mean of penalties."""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest

from smcsim import cli
from smcsim import scenarios as sc
from smcsim.tuning import run as tuning_run
from smcsim.tuning import tune
from smcsim.tuning.problem import PENALTY

SHORT = ["tune", "vdp-track", "--set", "duration=2", "--particles", "4", "--iters", "2"]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("ck") / "tune.ckpt.npz"
    assert cli.main([*SHORT, "--checkpoint", str(path)]) == 0
    return path.read_bytes()


def _npz(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _damaged(whole: bytes, damage: str) -> bytes:
    with np.load(io.BytesIO(whole)) as data:
        arrays = {k: data[k] for k in data.files}
    if damage == "truncated":
        return whole[: len(whole) // 2]
    if damage == "not an archive":
        return b"this is not a checkpoint\n"
    if damage == "empty":
        return b""
    if damage == "arrays missing":
        return _npz(meta=arrays["meta"], count=arrays["count"])
    if damage == "wrong shapes":
        return _npz(**{**arrays, "x0": arrays["x0"][:, :1]})
    if damage == "costs misshapen":
        return _npz(**{**arrays, "f1": arrays["f1"][:1]})
    if damage == "meta not json":
        return _npz(**{**arrays, "meta": np.array("{oops")})
    raise AssertionError(damage)


@pytest.mark.parametrize(
    "damage",
    [
        "truncated",
        "not an archive",
        "empty",
        "arrays missing",
        "wrong shapes",
        "costs misshapen",
        "meta not json",
    ],
)
def test_an_unreadable_checkpoint_is_one_line_and_left_as_it_was(
    tmp_path, checkpoint, damage, capsys
):
    path = tmp_path / "tune.ckpt.npz"
    path.write_bytes(_damaged(checkpoint, damage))
    before = path.read_bytes()
    code = cli.main([*SHORT, "--checkpoint", str(path), "--resume"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert f"--checkpoint {path}" in err and "left as it is" in err, err
    assert path.read_bytes() == before


def test_the_whole_checkpoint_still_resumes(tmp_path, checkpoint, capsys):
    path = tmp_path / "tune.ckpt.npz"
    path.write_bytes(checkpoint)
    args = ["--checkpoint", str(path), "--resume", "--json", str(tmp_path / "j")]
    assert cli.main([*SHORT, *args]) == 0
    assert json.loads((tmp_path / "j").read_text())["replayed_iterations"] == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--particles", "100000000"], r"--particles must be a whole number in \[2, 100000\]"),
        (["--particles", "1"], r"--particles must be a whole number in \[2, 100000\]"),
        (["--iters", "1000000000000"], r"--iters must be a whole number in \[1, 10000\]"),
        (["--iters", "0"], r"--iters must be a whole number in \[1, 10000\]"),
        (["--subpops", "0"], r"--subpops must be a whole number in \[1, 100000\]"),
        (["--subpops", "60"], r"--subpops must be at most --particles \(50\)"),
        # a traced loop (a delay that splits a period: the Python loop) has a memory cap;
        # a compiled one keeps no trace while tuning
        (
            ["--particles", "100000", "--set", "delay_steps=1"],
            r"100000 runs of 2000 control periods need 19\.4 GiB",
        ),
    ],
)
def test_every_tuning_size_has_a_range_and_a_memory_cap(args, message, monkeypatch, capsys):
    _refused_before_tuning(args, message, monkeypatch, capsys)


def _refused_before_tuning(args, message, monkeypatch, capsys) -> None:
    """``smcsim tune vdp-track ARGS`` is one line matching ``message``, status 2, and the
    optimiser never starts."""

    def refuse(*a, **k):
        raise AssertionError("the tuning run started before its inputs were checked")

    monkeypatch.setattr(tuning_run, "minimize", refuse)
    code = cli.main(["tune", "vdp-track", *args])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert re.search(message, err), err


def test_held_out_failures_are_counts_and_the_mean_covers_the_completed_runs(monkeypatch, capsys):
    held_out = [{"x10": -0.1}, {"dist_amp": 1e6}, {"true_damping": 3.5}]  # the second diverges
    monkeypatch.setattr(tuning_run, "validation_cases", lambda config: held_out)
    assert cli.main([*SHORT, "--json", "/dev/null"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "validation cases" in ln)
    assert "e+17" not in line and "e+18" not in line, line
    assert line.count("over 2 of 3 cases (1 failed)") == 2, line

    config = sc.load("vdp-track", {"duration": 2.0})
    report, _, _ = tune(
        config, "pid-smc", params=["kp", "k"], particles=4, iters=2, validation=held_out
    )
    val = report["validation"]
    for name in ("best", "paper"):
        costs = np.array(val[name])
        assert val[f"{name}_failed"] == 1 and costs[1] >= PENALTY
        assert val[f"{name}_mean"] == pytest.approx(np.mean(costs[[0, 2]]), rel=1e-12)
    assert report["penalty"] == PENALTY


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--vary", "kp=*0.5:1.5", "--samples", "2"], "--vary kp: that gain is tuned"),
        (["--case", "k=3"], "--case k=3: that gain is tuned"),
        (["--vary", "true_damping=*0.5:2", "--holdout-every", "0"], "--holdout-every must be"),
        (["--weights", "effort=-1", "--no-cap"], r"--weights effort must lie in \[0, inf\)"),
        (["--weights", "effort=nan"], "--weights effort must be a number, got nan"),
        (["--weights", "tv=inf"], r"--weights tv must lie in \[0, inf\)"),
    ],
)
def test_tuning_refuses_what_it_would_misapply(args, message, monkeypatch, capsys):
    _refused_before_tuning(args, message, monkeypatch, capsys)


def test_varying_a_tuned_gain_is_refused_in_python_too():
    from smcsim.tuning.robust import Envelope

    config = sc.load("vdp-track", {"duration": 1})
    with pytest.raises(ValueError, match="--vary kp: that gain is tuned"):
        tune(config, "pid-smc", params=["kp", "k"], envelope=Envelope(("kp=*0.5:1.5",), 2))


def test_resume_without_a_checkpoint_file_says_it_starts_afresh(tmp_path, capsys):
    ck = tmp_path / "t.npz"
    assert cli.main([*SHORT, "--checkpoint", str(ck), "--resume"]) == 0
    err = capsys.readouterr().err
    assert f"note: --resume: {ck} does not exist yet; starting the tuning afresh" in err
    assert ck.exists()
