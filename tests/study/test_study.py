"""Robustness studies: sampling, variations that reach the compiled model and the loop,
per-sample invariants, backends that agree, resume after a kill, and bad specs refused."""

from __future__ import annotations

import csv
import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import smcsim
from smcsim import scenarios as sc
from smcsim.cli import main
from smcsim.sim.engine import simulate
from smcsim.study import Study, parse_variation, run_study, summarize, wilson
from smcsim.study.store import read_rows

SHORT = {"duration": 2.0}


def test_samples_are_reproducible_and_independent_of_the_study_size():
    small = Study(
        "cartpole-balance",
        SHORT,
        ("pid-smc",),
        ("true_pole_mass=*0.5:2", "delay_steps=0:3"),
        samples=10,
        seed=4,
    ).design()
    again = Study(
        "cartpole-balance",
        SHORT,
        ("pid-smc",),
        ("true_pole_mass=*0.5:2", "delay_steps=0:3"),
        samples=30,
        seed=4,
    ).design()
    np.testing.assert_array_equal(
        small.values["true_pole_mass"], again.values["true_pole_mass"][:10]
    )
    np.testing.assert_array_equal(small.values["delay_steps"], again.values["delay_steps"][:10])
    masses = again.values["true_pole_mass"]
    assert 0.05 <= masses.min() and masses.max() <= 0.2  # relative to the model's 0.1 kg
    steps = again.values["delay_steps"]
    assert steps.dtype.kind == "i" and set(steps) <= {0, 1, 2, 3} and len(set(steps)) > 1
    other = Study(
        "cartpole-balance", SHORT, ("pid-smc",), ("true_pole_mass=*0.5:2",), samples=10, seed=5
    ).design()
    assert not np.array_equal(other.values["true_pole_mass"], masses[:10])


def test_a_parameter_held_as_lo_lo_leaves_every_other_draw_as_it_was():
    # how a study holds one factor of an envelope at its nominal value and keeps the plants
    # otherwise the same (benchmarks/planned_swingup.py's factors); removing its spec
    # instead would shift the draws of the specs after it
    specs = ("true_pole_mass=*0.5:1.5", "true_hinge_damping=0:0.02", "delay_periods=0:2")

    def design(*entries):
        return Study("cartpole-balance", SHORT, ("pid-smc",), entries, 20, 3).design().values

    drawn = design(*specs)
    held = design(specs[0], "true_hinge_damping=0:0", specs[2])
    np.testing.assert_array_equal(held["true_hinge_damping"], np.zeros(20))
    for name in ("true_pole_mass", "delay_periods"):
        np.testing.assert_array_equal(held[name], drawn[name])
    removed = design(specs[0], specs[2])
    assert not np.array_equal(removed["delay_periods"], drawn["delay_periods"])


def test_grid_and_list_axes_form_a_product_with_draws_per_cell():
    d = Study(
        "cartpole-balance",
        SHORT,
        ("pid",),
        ("delay_periods=0:2:3", "integrator=Euler,RK4", "true_cart_mass=0.8:1.2"),
        samples=4,
    ).design()
    assert d.size == 3 * 2 * 4 and d.axes[0] == ("delay_periods", (0, 1, 2))
    assert list(d.cell[:8]) == [0] * 4 + [1] * 4
    assert list(d.values["integrator"][:8]) == ["Euler"] * 4 + ["RK4"] * 4
    cell0 = d.values["true_cart_mass"][:4]
    assert len(set(cell0)) == 4 and np.all((0.8 <= cell0) & (cell0 <= 1.2))


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("bogus=1:2", "unknown parameter 'bogus'.*valid names: .*true_pole_mass"),
        ("true_pole_mass=-0.1:0.2", "true_pole_mass must lie in"),
        ("true_pole_inertia=1e-30:0.01", "MuJoCo rejects true_pole_inertia=1e-30"),
        ("true_pole_mass=1:2:0", "number of grid points"),
        ("true_pole_mass=a:b", "not a number"),
        ("true_pole_mass", "expected name=lo:hi"),
        ("delay_periods=0.5:2", "whole number"),
        ("integrator=Euler,Heun", "integrator must be one of"),
        ("force_limit=*0.5:2", "nominal value is inf"),
    ],
)
def test_bad_variations_are_one_line_errors(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_variation(spec, sc.load("cartpole-balance"))


def test_bad_specs_are_refused_before_any_run(tmp_path, capsys):
    out = tmp_path / "s.csv"
    start = time.perf_counter()
    rc = main(
        [
            "robust",
            "cartpole-balance",
            "--vary",
            "true_pole_mass=0:1",
            "--samples",
            "5",
            "--csv",
            str(out),
        ]
    )
    assert rc == 2 and not out.exists() and time.perf_counter() - start < 5
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "true_pole_mass must lie in (0" in err
    assert main(["robust", "cartpole-balance", "--vary", "true_pole_mass=0.1:1"]) == 2
    assert "--samples is needed" in capsys.readouterr().err
    assert main(["robust", "cartpole-balance", "--controller", "nope"]) == 2
    assert "unknown controller 'nope'" in capsys.readouterr().err
    assert main(["robust", "cartpole-balance", "--resume"]) == 2
    assert "--resume needs --csv" in capsys.readouterr().err
    # --workers is not silently dropped in favour of a cluster
    for cluster, message in (
        (["--scheduler", "tcp://127.0.0.1:9"], "with --scheduler, leave it out"),
        (["--dask-local", "2"], "give --workers or --dask-local, not both"),
    ):
        assert main(["robust", "cartpole-balance", "--workers", "2", *cluster]) == 2
        assert message in capsys.readouterr().err


def _stepper(batch, scenario="cartpole-balance", overrides=None):
    config = sc.load(scenario, overrides or {})
    n = len(next(iter(batch.values())))
    setup = sc.build(config, "pid", n=n, batch=batch)
    return setup.spec.plant.start(setup.spec.x0, config["physics_step"]).batch


def test_every_model_variation_reaches_the_compiled_model():
    values = np.array([0.3, 0.7])
    fields = {
        "true_cart_mass": lambda m: m.body_mass[1],
        "true_pole_mass": lambda m: m.body_mass[2],
        "true_pole_inertia": lambda m: m.body_inertia[2, 1],
        "true_pole_com": lambda m: m.body_ipos[2, 2],
        "true_slider_damping": lambda m: m.dof_damping[0],
        "true_hinge_damping": lambda m: m.dof_damping[1],
        "true_slider_friction": lambda m: m.dof_frictionloss[0],
        "true_hinge_friction": lambda m: m.dof_frictionloss[1],
        "true_motor_gain": lambda m: m.actuator_gainprm[0, 0],
        "true_force_limit": lambda m: m.actuator_ctrlrange[0, 1],
        "true_track_limit": lambda m: m.jnt_range[0, 1],
    }
    for key, read in fields.items():
        batch = _stepper({key: values})
        got = [read(batch.get_model(i)) for i in range(2)]
        np.testing.assert_allclose(got, values, err_msg=key)
    for key, name in (("physics_step", "timestep"), ("integrator", "integrator")):
        value = {"physics_step": 0.0005, "integrator": "RK4"}[key]
        model = sc.build(sc.load("cartpole-balance", {key: value}), "pid").spec.plant.model
        assert getattr(model.opt, name) == (value if key == "physics_step" else 1), key


def _run(scenario, controller, batch, **overrides):
    config = sc.load(scenario, {**SHORT, **overrides})
    n = len(next(iter(batch.values())))
    return sc.run(config, controller, n=n, batch=batch)


def test_loop_variations_change_the_loop_as_specified():
    # a delay of one control period is nsub physics steps, bit for bit
    r = _run(
        "cartpole-balance",
        "pid-smc",
        {"delay_periods": np.array([0, 1, 0]), "delay_steps": np.array([0, 0, 10])},
    )
    np.testing.assert_array_equal(r.state[1], r.state[2])
    assert not np.allclose(r.state[0], r.state[1])
    # a delayed actuator holds zero until the first command arrives: the first three
    # periods are those of a zero command, bit for bit
    zero = np.array([0.0, 0.0])
    r = _run(
        "cartpole-balance",
        "pid",
        {
            "delay_periods": np.array([3, 0]),
            "pid_kp": np.array([20.0, 0.0]),
            "pid_ki": zero,
            "pid_kd": zero,
        },
        dist="none",
    )
    np.testing.assert_array_equal(r.state[0, :4], r.state[1, :4])
    assert r.control[0, 0] != 0.0 and not np.array_equal(r.state[0, 5], r.state[1, 5])
    assert np.all(r.applied[0, :3] == 0.0) and r.applied[0, 3] == r.control[0, 0]
    # sensor noise: the recorded state is the true one; its stream follows run_index
    batch = {"noise_theta": np.array([1e-3, 0.0, 1e-3]), "run_index": np.array([7, 7, 7])}
    r = _run("cartpole-balance", "pid-smc", batch)
    assert not np.allclose(r.state[0], r.state[1])
    np.testing.assert_array_equal(r.state[0], r.state[2])
    np.testing.assert_array_equal(r.output[0], r.state[0, :, 1])
    # per-run disturbance amplitude and frequency equal the scalar runs
    batch = {"dist_amp": np.array([5.0, 10.0]), "dist_omega": np.array([2.0, 1.0])}
    r = _run("cartpole-balance", "pid-smc", batch)
    single = _run(
        "cartpole-balance", "pid-smc", {"kp": np.array([105.0])}, dist_amp=5.0, dist_omega=2.0
    )
    np.testing.assert_array_equal(r.state[0], single.state[0])
    # the analytic plants take the same loop variations
    for scenario, noise in (("tank-leak", "noise_level"), ("vdp-track", "noise_x1")):
        overrides = {"duration": 20.0} if scenario == "tank-leak" else {}
        r = _run(
            scenario,
            "pid-smc",
            {"delay_steps": np.array([0, 3]), noise: np.array([0.0, 0.0])},
            **overrides,
        )
        assert not np.allclose(r.state[0], r.state[1]), scenario


def test_tank_and_oscillator_true_parameters_change_the_plant():
    cases = (
        ("tank-leak", "true_radius", 20.0),
        ("tank-leak", "true_height", 60.0),
        ("tank-leak", "true_discharge", 45.0),
        ("tank-leak", "leak_k", 20.0),
        ("tank-leak", "leak_time", 15.0),
        ("vdp-track", "true_stiffness", 1.0),
        ("vdp-track", "true_damping", 1.0),
        ("vdp-track", "true_input_gain", 0.5),
    )
    for scenario, key, value in cases:
        overrides = {"duration": 30.0, "leak_time": 5.0} if scenario == "tank-leak" else {}
        config = sc.load(scenario, {**SHORT, **overrides})
        base = config[key] if key in ("leak_k", "leak_time") else math.nan  # nan: the model's
        r = _run(scenario, "pid", {key: np.array([base, value])}, **overrides)
        assert not np.allclose(r.state[0], r.state[1]), key


def test_every_sample_keeps_its_invariants():
    study = Study(
        "cartpole-swingup",
        {},
        ("swingup+pid-smc",),
        ("true_pole_mass=*0.7:1.3", "true_force_limit=6:12", "true_track_limit=0.6:1.5"),
        samples=8,
        seed=2,
        chunk=8,
    )
    out = run_study(study)
    assert len(out.rows) == 8
    for row in out.rows:
        assert row["status"] in ("ok", "diverged", "left_track")
        if row["status"] == "ok":
            assert all(
                row[k] is None or math.isfinite(row[k])
                for k in ("max_abs_force_n", "final_max_abs_theta_rad", "ise")
            )
            assert row["max_abs_force_n"] <= 10.0 + 1e-9  # the controller's clip
        reach = row["max_abs_cart_position_m"]
        if row["status"] == "left_track" or (
            reach is not None and reach >= row["true_track_limit"] - 1e-3
        ):
            assert not row["success"]
        if row["success"]:
            assert row["status"] == "ok" and row["final_max_abs_theta_rad"] < 0.05
    summary = summarize(
        out.rows, out.design, study.controllers, sc.SCENARIOS[study.scenario].primary_metric
    )
    s = summary["swingup+pid-smc"]
    assert s["samples"] == 8 and 0 <= s["success_rate"] <= 1
    lo, hi = s["success_rate_95ci"]
    assert lo <= s["success_rate"] <= hi


def test_wilson_interval_matches_its_closed_form():
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(50, 100) == pytest.approx((0.4038, 0.5962), abs=1e-4)
    assert wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)


def _small_study(**kw):
    return Study(
        "cartpole-balance",
        SHORT,
        ("pid-smc", "smc"),
        (
            "true_pole_mass=*0.5:2",
            "true_slider_friction=0:0.5",
            "delay_steps=0:5",
            "noise_theta=0:1e-3",
        ),
        samples=24,
        seed=3,
        chunk=6,
        **kw,
    )


def _fields(rows):
    return [json.dumps(r, sort_keys=True) for r in rows]


def test_backends_and_worker_counts_agree_sample_by_sample():
    study = _small_study()
    local = run_study(study)
    assert len(local.rows) == 48 and len({(r["controller"], r["sample"]) for r in local.rows}) == 48
    two = run_study(study, workers=2)
    cluster = run_study(study, dask_local=2)
    assert two.backend == "2 local processes" and cluster.backend.startswith("dask LocalCluster")
    assert _fields(local.rows) == _fields(two.rows) == _fields(cluster.rows)


def _robust_argv(tmp_path, name, *extra):
    return [
        sys.executable,
        "-m",
        "smcsim.cli",
        "robust",
        "cartpole-balance",
        "--set",
        "duration=3",
        "--controller",
        "pid-smc",
        "pid",
        "--vary",
        "true_pole_mass=*0.5:2",
        "delay_steps=0:8",
        "--samples",
        "60",
        "--chunk",
        "5",
        "--seed",
        "9",
        "--csv",
        str(tmp_path / name),
        *extra,
    ]


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_a_killed_study_resumes_without_redoing_or_dropping_a_sample(tmp_path):
    whole = subprocess.run(
        _robust_argv(tmp_path, "whole.csv"), capture_output=True, text=True, timeout=600
    )
    assert whole.returncode == 0, whole.stderr
    killed = tmp_path / "killed.csv"
    proc = subprocess.Popen(
        _robust_argv(tmp_path, "killed.csv"), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if killed.exists() and len(_rows(killed)) >= 20:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = len(_rows(killed))
    assert 20 <= partial < 120 and partial % 5 == 0, "killed mid-way, whole chunks on disk"
    resumed = subprocess.run(
        _robust_argv(tmp_path, "killed.csv", "--resume"),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"({(120 - partial) // 5} tasks run)" in resumed.stdout
    assert killed.read_text() == (tmp_path / "whole.csv").read_text()
    keys = [(r["controller"], r["sample"]) for r in _rows(killed)]
    assert len(keys) == len(set(keys)) == 120


def test_resume_refuses_another_studys_csv(tmp_path):
    path = tmp_path / "s.csv"
    run_study(_small_study(), csv=str(path))
    with pytest.raises(ValueError, match=r"holds another study .*seed"):
        run_study(
            Study(
                "cartpole-balance",
                SHORT,
                ("pid-smc", "smc"),
                (
                    "true_pole_mass=*0.5:2",
                    "true_slider_friction=0:0.5",
                    "delay_steps=0:5",
                    "noise_theta=0:1e-3",
                ),
                samples=24,
                seed=4,
                chunk=6,
            ),
            csv=str(path),
            resume=True,
        )
    assert len(read_rows(path, _small_study().to_json())) == 48


def test_robust_cli_writes_summary_csv_map_and_trace(tmp_path, capsys):
    argv = [
        "robust",
        "cartpole-balance",
        "--set",
        "duration=2.5",
        "--controller",
        "pid-smc",
        "pid",
        "--vary",
        "true_pole_mass=*0.5,1,2",
        "delay_periods=0,1",
        "--json",
        str(tmp_path / "s.json"),
        "--csv",
        str(tmp_path / "s.csv"),
        "--plot",
        str(tmp_path / "m.png"),
        "--rrd",
        str(tmp_path / "s.rrd"),
        "--worst",
        "1",
    ]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "success by cell" in text and "95 % CI" in text
    data = json.loads((tmp_path / "s.json").read_text())
    s = data["summary"]["pid-smc"]
    assert 0.0 <= s["success_rate"] <= 1.0 and s["samples"] == 6 and len(s["cells"]) == 6
    by = {(c["true_pole_mass"], c["delay_periods"]): c["success_rate"] for c in s["cells"]}
    assert by[(0.1, 0)] == 1.0 and by[(0.1, 1)] == 0.0  # nominal holds, one period falls
    assert (tmp_path / "m.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "s.rrd").stat().st_size > 1000
    assert len(_rows(tmp_path / "s.csv")) == 12


def test_study_rows_match_single_runs():
    study = Study(
        "vdp-track",
        {"duration": 5.0},
        ("pid-smc",),
        ("true_damping=1:5", "noise_x1=0:0.001"),
        samples=5,
        seed=1,
    )
    out = run_study(study)
    config = smcsim.load("vdp-track", {"duration": 5.0})
    for row in out.rows:
        batch = {
            "true_damping": np.array([row["true_damping"]]),
            "noise_x1": np.array([row["noise_x1"]]),
            "run_index": np.array([row["sample"]]),
        }
        setup = sc.build(config.with_overrides({"seed": 1}), "pid-smc", n=1, batch=batch)
        metrics = sc.scenario_metrics(config, simulate(setup.spec, setup.controller))
        assert metrics["ise"] == row["ise"]


def test_an_existing_dask_cluster_gives_the_same_rows():
    from distributed import LocalCluster

    study = Study(
        "vdp-track",
        {"duration": 3.0},
        ("pid-smc",),
        ("true_damping=*0.5:2",),
        samples=6,
        seed=2,
        chunk=2,
    )
    local = run_study(study)
    with LocalCluster(
        n_workers=1, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=None
    ) as cluster:
        remote = run_study(study, scheduler=cluster.scheduler_address)
    assert remote.backend == f"dask {cluster.scheduler_address}"
    assert _fields(local.rows) == _fields(remote.rows)
