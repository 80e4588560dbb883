"""The command line refuses what it would misapply, says what is wrong in one line, and
answers Ctrl-C at any moment with one line and status 130."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from smcsim import cli


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """A tune result of vdp-track's pid-smc."""
    path = tmp_path_factory.mktemp("gains") / "tuned.json"
    args = ["tune", "vdp-track", "--set", "duration=2", "--particles", "4", "--iters", "2"]
    assert cli.main([*args, "--json", str(path)]) == 0
    return path


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "cartpole-balance"], "tuned on scenario vdp-track, not cartpole-balance"),
        (["compare", "tank-leak"], "tuned on scenario vdp-track, not tank-leak"),
        (["run", "vdp-track", "--controller", "smc"], "gains of controller pid-smc, not smc"),
        (
            ["robust", "vdp-track", "--controller", "pid", "smc"],
            "gains of controller pid-smc, not pid or smc",
        ),
    ],
)
def test_gains_of_another_scenario_or_controller_are_refused(tuned, argv, message, capsys):
    assert cli.main([*argv, "--gains", str(tuned)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_gains_of_the_same_scenario_and_controller_apply(tuned, tmp_path, capsys):
    out = tmp_path / "run.json"
    args = ["run", "vdp-track", "--set", "duration=2", "--gains", str(tuned), "--json", str(out)]
    assert cli.main(args) == 0
    best = json.loads(tuned.read_text())["best_gains"]
    used = json.loads(out.read_text())["parameters"]
    assert all(used[k] == pytest.approx(v) for k, v in best.items())


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["run", "cartpole-swingup", "--set", "balance_law=lqr", "kp=50"],
            "kp: read by none of the controllers run (swingup with balance_law=lqr)",
        ),
        (
            ["run", "cartpole-swingup", "--set", "balance_design=weights"],
            "balance_design: read by none of the controllers run (swingup with "
            "balance_law=pid-smc)",
        ),
        (
            ["run", "cartpole-balance", "--controller", "lqr", "--set", "k=3", "phi=0.1"],
            "k, phi: read by none of the controllers run (lqr); leave them out",
        ),
        (
            ["run", "vdp-track", "--controller", "pid", "--set", "st_k1=3"],
            "st_k1: read by none of the controllers run (pid)",
        ),
        (
            ["robust", "cartpole-balance", "--controller", "pid", "lqr", "--vary", "kp=50:60"],
            "kp: read by none of the controllers run (pid, lqr)",
        ),
        (
            ["tune", "vdp-track", "--controller", "smc", "--set", "kd=3"],
            "kd: read by none of the controllers run (smc)",
        ),
        (
            ["tune", "cartpole-swingup", "--set", "balance_law=lqr", "--params", "k"],
            "k: read by none of the controllers run (swingup with balance_law=lqr)",
        ),
    ],
)
def test_a_gain_no_controller_run_reads_is_refused_before_any_run(argv, message, tmp_path, capsys):
    # set or varied, a gain the controllers run do not read would be accepted and ignored
    out = tmp_path / "out.json"
    assert cli.main([*argv, "--json", str(out)]) == 2
    captured = capsys.readouterr()
    assert message in captured.err and len(captured.err.strip().splitlines()) == 1
    assert captured.out == "" and not out.exists()


def test_a_gain_read_by_one_of_the_controllers_run_is_taken(tmp_path, capsys):
    # compare runs every law: the paper's law reads kp; the balance-law names too
    out = tmp_path / "compare.json"
    args = ["compare", "vdp-track", "--set", "duration=1", "kp=50", "--json", str(out)]
    assert cli.main(args) == 0
    assert json.loads(out.read_text())["parameters"]["kp"] == 50
    capsys.readouterr()
    out = tmp_path / "run.json"
    args = ["run", "cartpole-swingup", "--set", "balance_law=lqr", "lqr_q_x_int=0.5"]
    args += ["--set", "duration=1", "transient=0.5", "--json", str(out)]
    assert cli.main(args) in (0, 1), capsys.readouterr().err
    assert json.loads(out.read_text())["parameters"]["lqr_q_x_int"] == 0.5


def test_a_bind_address_not_of_this_machine_is_not_called_a_port_in_use(capsys):
    # 192.0.2.0/24 is reserved for documentation: never an address of this machine
    code = cli.main(["run", "vdp-track", "--set", "duration=1", "--serve", "--bind", "192.0.2.7"])
    err = capsys.readouterr().err
    assert code == 2 and "--bind 192.0.2.7: not an address of this machine" in err, err
    assert "in use" not in err and len(err.strip().splitlines()) == 1


def test_list_params_of_an_unknown_scenario_prints_only_the_error(capsys):
    assert cli.main(["list", "--params", "nosuch"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "unknown scenario 'nosuch'" in captured.err


@pytest.fixture(scope="module")
def interpreter_start_s() -> float:
    """How long this machine's Python takes to start with this environment's site
    packages (the editable install's finder included), before any of smcsim runs: a
    signal within it meets Python's own start-up, which no program can answer."""
    argv = [sys.executable, "-c", "pass"]
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True)
        walls.append(time.perf_counter() - t0)
    return max(walls)


SWALLOWED = """
import os, signal, sys, time
import smcsim.cli as cli
from smcsim import _entry
real = cli.main
def main(argv):
    # a library that drops a Ctrl-C on its way (an optional import's except ImportError)
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)
    except KeyboardInterrupt:
        pass
    return real(argv)
cli.main = main
sys.exit(_entry.main(["run", "vdp-track", "--set", "duration=1000"]))
"""


# C code that meets a Ctrl-C and raises its own error in its place, the interrupt lost
# (numpy's import of datetime through PyCapsule_Import): at start-up, before the command
# line runs, and inside a command
REPLACED = """
import os, signal, sys, time
import smcsim.cli as cli
from smcsim import _entry
def replace(real):
    def run(arg):
        interrupted = False
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:
            interrupted = True
        if interrupted:  # raised outside the handler: no trace of the interrupt
            raise {error}('PyCapsule_Import could not import module "datetime"')
        return real(arg)
    return run
{patch}
sys.exit(_entry.main(["run", "vdp-track", "--set", "duration=1000"]))
"""


@pytest.mark.parametrize(
    "script",
    [
        SWALLOWED,
        REPLACED.format(error="ImportError", patch="cli.main = replace(cli.main)"),
        REPLACED.format(
            error="ValueError", patch="cli.commands.cmd_run = replace(cli.commands.cmd_run)"
        ),
    ],
    ids=["swallowed", "replaced-at-start-up", "replaced-in-the-command"],
)
def test_a_ctrl_c_that_a_library_swallowed_or_replaced_still_ends_the_command(script):
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr == "smcsim: interrupted\n" and proc.stdout == ""


def test_the_entry_point_loads_nothing_before_its_sigint_handler():
    """The command answers Ctrl-C from its first milliseconds: the entry point's import
    loads no other part of smcsim and none of the packages that take tens of ms."""
    script = (
        "import sys; before = set(sys.modules); import smcsim._entry; "
        "print(' '.join(sorted(set(sys.modules) - before)))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    )
    loaded = set(proc.stdout.split())
    assert {m for m in loaded if m.split(".")[0] == "smcsim"} == {
        "smcsim",
        "smcsim._entry",
        "smcsim.interrupt",
    }
    heavy = {"concurrent", "multiprocessing", "logging", "numpy", "numba", "mujoco", "dask"}
    assert not {m.split(".")[0] for m in loaded} & heavy, sorted(loaded)


@pytest.mark.parametrize("delay", [0.05, 0.15, 0.3, 0.6, 0.8, 0.9, 1.0, 2.0])
def test_ctrl_c_at_any_moment_is_one_line_and_status_130(delay, interpreter_start_s):
    """From start-up (numpy, numba and MuJoCo still importing) to the simulation: each
    delay counts from the moment the interpreter hands over to smcsim."""
    argv = [sys.executable, "-m", "smcsim", "run", "cartpole-balance", "--set", "duration=1000"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(interpreter_start_s + delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err == "smcsim: interrupted\n", err
