"""What the commands print: units, only the metrics that apply, warnings naming their
run, progress on a terminal only, and clear refusals of unknown gains and bad states."""

from __future__ import annotations

import json

import numpy as np
import pytest

import smcsim
from smcsim import cli
from smcsim import scenarios as sc
from smcsim.cli.progress import fraction_callback
from smcsim.control.controllers import build_controller
from smcsim.plants.cartpole import CartPoleNominal, CartPoleParams
from smcsim.plants.mjcf import build_model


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
    with pytest.raises(
        ValueError, match=r"switching must be one of default, sat, sign, got 'tanh'"
    ):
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


def test_initial_states_out_of_range_are_refused_before_any_run():
    with pytest.raises(ValueError, match=r"theta0 must lie in \[-100, 100\]"):
        sc.load("cartpole-balance", {"theta0": 1e308})
    with pytest.raises(ValueError, match=r"x10 must lie in \[-100, 100\]"):
        sc.build(sc.load("vdp-track"), "pid-smc", n=2, batch={"x10": np.array([0.0, 1e9])})
