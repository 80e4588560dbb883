"""The fair benchmark's machinery on a small budget: the table and fronts, the same numbers
on every backend, resume after SIGKILL, and its inputs checked before any run."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import time

import numpy as np
import pytest
from helpers import ROOT, cli_argv

from smcsim import scenarios as sc
from smcsim.cli import main
from smcsim.io import to_jsonable
from smcsim.sim.metrics import FINAL_CART_M
from smcsim.tuning.benchmark import (
    DEFAULT_LAWS,
    LAWS,
    LEAN_LOOP,
    TANK_PROTOCOL,
    TASKS,
    TERM_SHARE,
    Budget,
    _setup,
    front,
    run_benchmark,
    sensitivity,
    task_weights,
)
from smcsim.tuning.parallel import Backend

SMALL = Budget(
    particles=4, iters=2, seeds=2, samples=2, holdout=5, sweep=(0.0, 10.0), sensitivity=(10.0,)
)
SMALL_ARGS = (
    "--particles 4 --iters 2 --seeds 2 --robust-samples 2 --holdout 5 --sweep 0,10 --sensitivity 10"
)


def _numbers(report):
    """Every unit's result without its wall time."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in report["results"]]


def _dominated(p, q):
    return q[0] <= p[0] and q[1] <= p[1] and (q[0] < p[0] or q[1] < p[1])


def test_front_keeps_exactly_the_points_no_other_beats():
    rng = np.random.default_rng(3)
    pts = [tuple(p) for p in rng.random((40, 2))] + [(0.5, 0.5), (0.5, 0.5)]
    kept = front(pts)
    for i in kept:
        assert not any(_dominated(pts[i], q) for q in pts)
    for i in set(range(len(pts))) - set(kept):
        assert any(_dominated(pts[i], q) for q in pts) or pts[i] in [pts[k] for k in kept]
    assert [pts[i][0] for i in kept] == sorted(pts[i][0] for i in kept)


@pytest.fixture(scope="module")
def small_report():
    return run_benchmark("vdp-track", laws=["pid", "pid-smc"], budget=SMALL)


def test_the_table_has_every_law_and_mode_and_pools_the_seeds_draws(small_report):
    rows = small_report["tables"]["summary"]["rows"]
    assert [(r[0], r[1]) for r in rows] == [
        (f"`{law}`", mode)
        for law in ("pid", "pid-smc")
        for mode in ("defaults", "nominal", "robust")
    ]
    for law in ("pid", "pid-smc"):
        for mode in ("nominal", "robust"):
            judged = [
                r
                for r in small_report["results"]
                if r["law"] == law and r["mode"] == mode and r["holdout"]
            ]
            assert [r["seed"] for r in judged] == [0, 1]
            assert all(r["holdout"]["samples"] == SMALL.holdout for r in judged)
    # the sweep's and the sensitivity's runs are the first seed's nominal tuning with one
    # weight scaled: effort x 0 and x 10 (shared), chatter x 10
    scaled = [r for r in small_report["results"] if r["scale"] is not None]
    assert {(r["law"], r["seed"], r["mode"]) for r in scaled} == {
        ("pid", 0, "nominal"),
        ("pid-smc", 0, "nominal"),
    }
    assert sorted((r["law"], r["scale"]["weight"], r["scale"]["factor"]) for r in scaled) == [
        (law, w, f)
        for law in ("pid", "pid-smc")
        for w, f in (("chatter", 10.0), ("effort", 0.0), ("effort", 10.0))
    ]
    assert small_report["overrides"] == {"u_limit": 25.0}
    for r in small_report["results"]:
        assert r["nominal"]["max_abs_u"] <= 25.0 + 1e-9  # the task's actuator limit


def test_every_pareto_front_is_non_dominated_and_covers_its_points(small_report):
    for law, entry in small_report["pareto"].items():
        pts = entry["points"]
        assert pts, law
        for key, kept in (("max_abs_u", "front_peak_u"), ("control_tv_steady", "front_steady_tv")):
            xy = [(p["ise"], p[key]) for p in pts]
            for i in entry[kept]:
                assert not any(_dominated(xy[i], q) for q in xy)
            for i in set(range(len(xy))) - set(entry[kept]):
                assert any(_dominated(xy[i], xy[k]) or xy[i] == xy[k] for k in entry[kept])


def test_the_defaults_row_scores_the_scenarios_own_gains(small_report):
    config = sc.load("vdp-track", {"u_limit": 25.0})
    unit = next(
        r for r in small_report["results"] if r["law"] == "pid-smc" and r["mode"] == "defaults"
    )
    assert unit["gains"] == {n: config[n] for n in unit["gains"]}
    run = sc.run(config, "pid-smc")
    assert unit["nominal"]["ise"] == pytest.approx(sc.scenario_metrics(config, run)["ise"])


def test_every_backend_gives_the_same_numbers_from_one_pool(small_report, monkeypatch):
    from smcsim.tuning import parallel

    spawned = []

    def spawn(workers):
        spawned.append(workers)
        return spawn_pool(workers)

    spawn_pool = parallel.spawn_pool
    monkeypatch.setattr(parallel, "spawn_pool", spawn)
    procs = run_benchmark(
        "vdp-track", laws=["pid", "pid-smc"], budget=SMALL, backend=Backend(workers=2)
    )
    assert _numbers(procs) == _numbers(small_report)
    assert spawned == [2]  # one pool of workers for the 12 tuned units, not one per unit


def test_a_killed_benchmark_resumes_to_the_same_result(tmp_path, small_report):
    ck, out = tmp_path / "bench.ck.json", tmp_path / "bench.json"
    args = f"benchmark vdp-track --laws pid,pid-smc {SMALL_ARGS} --checkpoint {ck} --json {out}"
    argv = cli_argv(*args.split())
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    done = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if ck.exists():
            done = len(json.loads(ck.read_text())["units"])
            if done >= 3:
                break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL  # killed mid-run, not finished
    assert 3 <= len(json.loads(ck.read_text())["units"]) < len(small_report["results"])
    assert not out.exists()
    assert main([*argv[3:], "--resume"]) == 0
    assert _numbers(json.loads(out.read_text())) == _numbers(to_jsonable(small_report))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--laws", "pid,bang-bang"], "unknown law 'bang-bang'"),
        (["--sweep", "0,x"], "--sweep expects comma-separated numbers"),
        (["--sweep", "-1"], "--sweep factors must be finite numbers >= 0"),
        (["--sweep", ""], "--sweep expects comma-separated numbers"),
        (["--sweep", "0,,1"], "--sweep expects comma-separated numbers"),
        (["--sweep", "0,10,0"], "--sweep gives the factor 0 twice"),
        (["--sensitivity", "10,10"], "--sensitivity gives the factor 10 twice"),
        (["--sensitivity", "0.1,"], "--sensitivity expects comma-separated numbers"),
        (["--sensitivity", "-2"], "--sensitivity factors must be finite numbers >= 0"),
        (["--laws", ""], "--laws expects comma-separated law names, got ''"),
        (["--laws", "pid,,smc"], "--laws expects comma-separated law names"),
        (["--laws", "pid,pid"], "--laws names pid twice"),
        (["--weights", "effort=-1"], "--weights effort must lie in [0, inf), got -1"),
        (["--weights", "effort=nan"], "--weights effort must be a number, got nan"),
        (["--weights", "chatter=inf"], "--weights chatter must lie in [0, inf)"),
        (["--seeds", "0"], "--seeds must be a whole number in [1, 1000]"),
        (["--robust-samples", "-1"], "--robust-samples must be a whole number"),
        (["--resume"], "--resume needs --checkpoint"),
        (["--weights", "cart=1"], "weight cart weighs the cart's excursion: vdp-track has no cart"),
        (["--weights", "speed=1"], "unknown cost weights ['speed']"),
    ],
)
def test_bad_input_is_one_line_before_any_run(tmp_path, capsys, extra, message):
    ck = tmp_path / "ck.json"
    given = [] if "--resume" in extra else ["--checkpoint", str(ck)]
    assert main(["benchmark", "vdp-track", *given, *extra]) == 2
    out, err = capsys.readouterr()
    assert err.startswith("smcsim: error: ") and message in err and err.count("\n") == 1, err
    assert out == "" and not ck.exists()  # refused before the first unit: nothing ran


def test_an_unreachable_scheduler_is_refused_before_the_first_unit(tmp_path, capsys):
    from helpers import free_port

    ck = tmp_path / "ck.json"
    argv = ["benchmark", "vdp-track", "--checkpoint", str(ck), *SMALL_ARGS.split()]
    scheduler = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    assert main([*argv, "--scheduler", scheduler, "--connect-timeout", "1"]) == 2
    out, err = capsys.readouterr()
    assert "no Dask scheduler answered within 1 s" in err
    assert out == "" and not ck.exists()


def test_resume_without_a_checkpoint_file_says_it_starts_afresh(tmp_path, capsys):
    ck = tmp_path / "ck.json"
    argv = ["benchmark", "vdp-track", "--laws", "pid", *SMALL_ARGS.split()]
    assert main([*argv, "--checkpoint", str(ck), "--resume"]) == 0
    err = capsys.readouterr().err
    assert f"note: --resume: {ck} does not exist yet; starting the benchmark afresh" in err
    assert ck.exists()


def test_a_checkpoint_of_other_settings_is_refused(tmp_path, capsys):
    ck = tmp_path / "ck.json"
    ck.write_text(json.dumps({"meta": {"task": "tank-leak"}, "units": {}}))
    assert main(["benchmark", "vdp-track", "--checkpoint", str(ck), "--resume"]) == 2
    assert "holds a benchmark with other settings" in capsys.readouterr().err


def test_every_task_runs_every_law_it_names():
    for name, task in TASKS.items():
        config = task.config()
        assert config.name == task.scenario and task.vary
        for law in LAWS.values():
            assert law.controller in config.scenario.controllers, (name, law.label)


def test_the_van_der_pol_task_states_the_ideal_controls_peak():
    """u = y_d'' + a y_d - mu (1 - y_d^2) y_d' - d on the task's reference and disturbance,
    over a period of both: its peak is the figure the task and docs/benchmark.md state."""
    config = TASKS["vdp-track"].config()
    t = np.linspace(0.0, 2 * np.pi, 200_001)
    amp, omega = config["ref_amp"], config["ref_omega"]
    y, y1, y2 = (
        amp * np.sin(omega * t),
        amp * omega * np.cos(omega * t),
        -amp * omega**2 * np.sin(omega * t),
    )
    d = config["dist_amp"] * np.sin(config["dist_omega"] * t)
    ideal = y2 + 2.0 * y - 3.0 * (1 - y**2) * y1 - d
    stated = f"peaks at {np.abs(ideal).max():.2f}"
    assert stated in TASKS["vdp-track"].why
    assert stated in (ROOT / "docs" / "benchmark.md").read_text()
    assert config["u_limit"] - np.abs(ideal).max() >= 15.0


def test_each_tasks_control_scale_is_the_control_that_holds_its_reference():
    """The scale the weights are made from, per task, from the task's own plant: the rig's
    matched disturbance, the paper's F = -d / g(0), the tank's steady inflow at its top set
    point with the leak open, Van der Pol's ideal control (the test above)."""
    rig = TASKS["cartpole-balance-rig"].config()
    assert rig["dist_channel"] == "cart"
    assert TASKS["cartpole-balance-rig"].control_scale == rig["dist_amp"]
    paper = TASKS["cartpole-balance"].config()
    spec = sc.build(paper, "pid-smc").spec
    _, g0 = spec.nominal.affine(0.0, np.zeros(1), np.zeros(1))  # theta'' per N, upright
    assert paper["dist_channel"] == "pole"
    assert TASKS["cartpole-balance"].control_scale == pytest.approx(
        paper["dist_amp"] / abs(g0[0]), abs=0.01
    )
    tank = TASKS["tank-leak"].config()
    top = max(float(v) for v in tank["ref_levels"].split(","))
    hold = (tank["discharge"] + tank["leak_k"]) * np.sqrt(top)  # outflow + leak at 35 cm
    assert TASKS["tank-leak"].control_scale == pytest.approx(hold, abs=0.5)
    assert hold <= 400.0  # within the pump
    vdp = TASKS["vdp-track"]
    assert f"peaks at {vdp.control_scale:.2f}" in vdp.why


def test_the_tank_task_is_the_scenario_shortened_alike_for_every_law():
    """TANK_PROTOCOL: 8.3 times fewer control periods a run than the scenario, the first set
    point held 160 s once reached; the paper's PID-SMC gains still reach both set points
    within their windows, with the scenario's ISE and steady TV (the step at the second
    set point, no chatter at 0.025 s), and the PID's slow untuned gains get the scenario's
    verdict."""
    task, scenario = TASKS["tank-leak"].config(), sc.load("tank-leak")
    assert TASKS["tank-leak"].overrides is TANK_PROTOCOL
    configs = {"task": task, "scenario": scenario}
    periods = {k: c["duration"] / c["control_period"] for k, c in configs.items()}
    assert periods["scenario"] / periods["task"] == pytest.approx(120_000 / 14_400)
    ref_times = [float(t) for t in task["ref_times"].split(",")]
    assert [*ref_times[1:], task["leak_time"], task["duration"]] == [200.0, 280.0, 360.0]
    assert task["success_window"] == 40.0
    metrics, results = {}, {}
    for key, config in configs.items():
        for law in ("pid-smc", "pid"):
            results[key, law] = sc.run(config, law)
            metrics[key, law] = sc.scenario_metrics(config, results[key, law])
    short, long = metrics["task", "pid-smc"], metrics["scenario", "pid-smc"]
    assert short["success"] and long["success"]
    assert short["ise"] == pytest.approx(long["ise"], rel=2e-3)
    assert short["control_tv_steady"] == pytest.approx(long["control_tv_steady"], rel=0.01)
    assert metrics["scenario", "pid"]["success"] == metrics["task", "pid"]["success"]
    # the first set point is reached within 40 s, so it is held 160 s before the step
    run = results["task", "pid-smc"]
    reached = run.time[np.argmax(np.abs(run.error[0]) <= task["success_tol"])]
    assert reached <= 40.0


def test_the_weights_come_from_the_task_alone():
    """Each term at its scale costs TERM_SHARE of the ISE of a run held at its success band,
    whatever the laws' gains: changing a scenario gain leaves the weights alone."""
    for name, task in TASKS.items():
        config = task.config()
        band = config["success_tol"] ** 2 * config["duration"]
        scale = {
            "effort": task.control_scale**2 * config["duration"],
            "chatter": task.control_scale * (config["duration"] - config["transient"]),
            "cart": FINAL_CART_M**2 * config["duration"],
        }
        assert set(task.weights) == set(task.terms), name
        for term, w in task.weights.items():
            assert w * scale[term] == pytest.approx(TERM_SHARE * band, rel=5e-3), (name, term)
        regained = dataclasses.replace(task, overrides={**task.overrides, "kp": 1.0})
        assert regained.weights == task.weights
    assert TASKS["cartpole-balance-rig"].terms == ("effort", "chatter", "cart")
    with pytest.raises(ValueError, match="no scale for the cost term 'ptp'"):
        task_weights(TASKS["vdp-track"].config(), 1.0, ("ptp",))


def test_every_law_tunes_what_it_needs_on_each_task():
    """phi with sat switching, the lean loop for a law that sees only theta on the rig, the
    cart's integral for the LQR there; the defined-with-sign laws no phi."""
    rig, vdp = TASKS["cartpole-balance-rig"], TASKS["vdp-track"]
    tuned = {law: _setup(rig, LAWS[law])[2] for law in LAWS}
    for law in ("smc", "pid-smc-eq", "pid-smc"):
        assert "phi" in tuned[law] and set(LEAN_LOOP) <= set(tuned[law]), law
        assert _setup(rig, LAWS[law])[0]["switching"] in ("sat", "default")
    for law in ("pid-smc/super-twisting", "pid-smc/discrete", "smc/sign", "pid-smc-eq/sign"):
        assert "phi" not in tuned[law] and set(LEAN_LOOP) <= set(tuned[law]), law
    assert set(LEAN_LOOP) <= set(tuned["pid"])
    assert "lqr_q_x_int" in tuned["lqr"] and not set(LEAN_LOOP) & set(tuned["lqr"])
    off_rig = _setup(vdp, LAWS["pid-smc"])[2]
    assert "phi" in off_rig and not set(LEAN_LOOP) & set(off_rig)
    assert "lqr_q_x_int" not in _setup(vdp, LAWS["lqr"])[2]
    # the paper's balance has no track: the cart may drift, no integral pulls it back
    assert "lqr_q_x_int" not in _setup(TASKS["cartpole-balance"], LAWS["lqr"])[2]
    assert "smc/sign" not in DEFAULT_LAWS and "smc" in DEFAULT_LAWS


def _unit(law, cost, weight="", factor=1.0):
    return {
        "law": law,
        "mode": "nominal",
        "seed": 0,
        "scale": {"weight": weight, "factor": factor} if weight else None,
        "cost": cost,
    }


def test_the_sensitivity_orders_the_laws_by_cost_at_each_setting():
    results = [
        _unit("a", 1.0),
        _unit("b", 2.0),
        _unit("a", 5.0, "effort", 10.0),
        _unit("b", 3.0, "effort", 10.0),
        _unit("a", None, "chatter", 10.0),  # its tuning found no completed run: last
        _unit("b", 9.0, "chatter", 10.0),
        _unit("a", 0.5, "chatter", 0.1),  # b has no unit at this setting: no row
    ]
    rows, values = sensitivity(results, ["a", "b"], ["effort", "chatter"], [0.1, 10.0])
    assert rows == [
        ["the task's weights", "`a` < `b`", "`a`"],
        ["effort x 10", "`b` < `a`", "`b`"],
        ["chatter x 10", "`b` < `a`", "`b`"],
    ]
    assert values["sensitivity.base.best"] == "a"
    assert values["sensitivity.chatterx10.order"] == "b < a"
    assert values["sensitivity.same_best"] == "0 of 2"
    assert values["sensitivity.effortx10.cost.b"] == "3"
    assert "sensitivity.chatterx0.1.best" not in values


def test_tuned_on_the_twin_it_is_judged_on_mujoco_and_on_the_twin():
    budget = Budget(particles=4, iters=2, seeds=1, samples=2, holdout=6, sweep=(), sensitivity=())
    report = run_benchmark("cartpole-balance-rig", laws=["lqr"], budget=budget, plant="twin")
    assert report["plant"] == "twin"
    assert report["tables"]["summary"]["columns"][-1].startswith("held-out success on the twin")
    for unit in report["results"]:
        engine, twin = unit["holdout"], unit["holdout_tuned_plant"]
        assert engine["samples"] == twin["samples"] == 6
        assert engine["successes"] == twin["successes"]  # the twin's verdicts are MuJoCo's
    default = run_benchmark("cartpole-balance-rig", laws=["lqr"], budget=budget)
    assert default["plant"] == "twin"  # the cart-pole tasks tune on the twin by default
    mujoco = run_benchmark("cartpole-balance-rig", laws=["lqr"], budget=budget, plant="mujoco")
    assert "holdout_tuned_plant" not in mujoco["results"][0]
    assert mujoco["results"][0]["nominal"] == report["results"][0]["nominal"]  # defaults
    with pytest.raises(ValueError, match="applies to the cart-pole tasks; vdp-track"):
        run_benchmark("vdp-track", laws=["pid"], budget=budget, plant="twin")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["tune", "vdp-track", "--plant", "twin"], "--plant applies to the cart-pole scenarios"),
        (
            ["robust", "cartpole-balance", "--plant", "twin", "--set", "plant=mujoco"],
            "--plant twin and --set plant=mujoco disagree",
        ),
    ],
)
def test_plant_is_refused_where_it_does_not_apply(capsys, argv, message):
    assert main(argv) == 2
    assert message in capsys.readouterr().err
