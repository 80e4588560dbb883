"""Robust tuning: risk measures, plants with common random numbers, exact capping for
every risk, the held-out draw, backends that agree bit for bit, a killed run that
resumes, a lost worker retried, and the command line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from helpers import kill_after

import smcsim
from smcsim.cli import main
from smcsim.study import Study, run_study, summarize
from smcsim.tuning import Space, TuningProblem, tune
from smcsim.tuning.parallel import Backend, Evaluator
from smcsim.tuning.problem import DIVERGED, INFEASIBLE
from smcsim.tuning.risk import Risk
from smcsim.tuning.robust import Envelope, plant_cases

VDP = {"duration": 3.0, "noise_x1": 2e-3, "noise_x2": 2e-2}
VARY = ("true_damping=*0.5:1.5", "true_input_gain=*0.8:1.2", "delay_periods=0,1")
PARAMS = ["kp", "kd", "k"]


def _problem(risk="mean", samples=3, seed=4):
    config = smcsim.load("vdp-track", VDP)
    config, cases = plant_cases(config, "pid-smc", Envelope(VARY, samples), seed)
    return TuningProblem(config, "pid-smc", Space.make(PARAMS), cases, risk=Risk.parse(risk))


def _points(n=12, seed=1):
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [10 ** rng.uniform(1.0, 2.0, n), 10 ** rng.uniform(-0.3, 0.3, n), rng.uniform(5, 40, n)]
    )


@pytest.mark.parametrize(
    ("text", "kind", "q"),
    [("mean", "mean", 1.0), ("worst", "worst", 1.0), ("cvar:0.25", "cvar", 0.25)],
)
def test_risk_measures_parse_and_match_their_closed_forms(text, kind, q):
    risk = Risk.parse(text)
    assert (risk.kind, risk.q, str(risk)) == (kind, q, text)
    rng = np.random.default_rng(0)
    costs = rng.uniform(0, 10, (50, 8))
    ranked = np.sort(costs, axis=1)[:, ::-1]
    expected = {
        "mean": costs.mean(axis=1),
        "worst": ranked[:, 0],
        "cvar": ranked[:, :2].mean(axis=1),
    }
    np.testing.assert_allclose(risk(costs), expected[kind], rtol=1e-15)
    # monotone in every plant's cost: the property that keeps the cost cap exact
    for j in range(8):
        raised = costs.copy()
        raised[:, j] += rng.uniform(0, 5, 50)
        assert np.all(risk(raised) >= risk(costs))


@pytest.mark.parametrize("text", ["cvar", "cvar:0", "cvar:1.5", "cvar:x", "max", "mean:2", ""])
def test_a_bad_risk_is_a_one_line_error_naming_the_option(text):
    with pytest.raises(ValueError, match="--risk") as err:
        Risk.parse(text)
    assert "\n" not in str(err.value)


def test_the_tuning_plants_are_the_studys_samples_with_their_noise_streams():
    config = smcsim.load("vdp-track", VDP)
    tuned, cases = plant_cases(config, "pid-smc", Envelope(VARY, 3), 4)
    plan = Study("vdp-track", VDP, ("pid-smc",), VARY, 3, 4).design()
    assert len(cases) == plan.size == 6  # two delay cells x three draws
    assert [{k: v for k, v in c.items() if k != "run_index"} for c in cases] == [
        plan.sample(i) for i in range(6)
    ]
    assert [c["run_index"] for c in cases] == list(range(6)) and tuned["seed"] == 4


def test_common_random_numbers_a_points_costs_do_not_depend_on_its_neighbours():
    problem = _problem()
    values = _points()
    risk, costs = problem.case_costs(values)
    assert costs.shape == (12, 6) and np.all(costs < 1e16)
    alone = [problem.case_costs(values[i : i + 1])[1][0] for i in (0, 5, 11)]
    for i, row in zip((0, 5, 11), alone, strict=True):
        np.testing.assert_array_equal(row, costs[i])
    # the same gains twice in a population: the same noise and plants, the same costs
    twice = problem.case_costs(values[[3, 3]])[1]
    np.testing.assert_array_equal(twice[0], twice[1])
    # the plants differ (the noise and the true plant), so their costs do
    assert np.unique(costs[0]).size == 6
    np.testing.assert_array_equal(risk, costs.mean(axis=1))


@pytest.mark.parametrize("text", ["mean", "cvar:0.34", "worst"])
def test_capping_is_exact_for_every_risk(text):
    problem = _problem(text)
    values = _points(16)
    full = problem.score(values)
    # bounds below and above each point's cost, one point infeasible
    rng = np.random.default_rng(2)
    low = rng.random(16) < 0.5
    bound = np.where(low, full * rng.uniform(0.3, 0.95, 16), full * rng.uniform(1.05, 3, 16))
    values[7, 1] = -1.0  # kd <= 0: cannot run
    capped = problem.score(values, bound=bound)
    assert capped[7] == INFEASIBLE
    keep = np.arange(16) != 7
    # a point at or under its bound costs its full cost, bit for bit; one above it a lower
    # bound of its cost that still passes the bound: a swarm takes the same steps
    np.testing.assert_array_equal(capped[keep & ~low], full[keep & ~low])
    assert np.all(capped[keep & low] > bound[keep & low])
    assert np.all(capped[keep & low] <= full[keep & low])
    assert problem.stopped_points > 0


def test_a_diverged_plant_stops_its_point_at_once_under_the_worst_risk():
    problem = _problem("worst")
    values = np.array([[100.0, 1e-9, 10.0]])  # kd 1e-9: every plant diverges
    full = problem.score(values)
    assert full[0] >= DIVERGED
    capped = problem.score(values, bound=np.array([1.0]))
    assert capped[0] > 1.0
    assert problem.periods_simulated < 0.5 * problem.periods_started


@pytest.mark.parametrize("risk", ["cvar:0.5", "worst"])
def test_capped_robust_tuning_takes_exactly_the_uncapped_steps(risk):
    config = smcsim.load("vdp-track", VDP)
    kwargs = dict(
        params=PARAMS,
        particles=8,
        iters=5,
        seed=3,
        validation=[],
        risk=risk,
        envelope=Envelope(VARY, 2, holdout=4),
    )
    full, full_res, _ = tune(config, "pid-smc", cap=False, **kwargs)
    capped, capped_res, _ = tune(config, "pid-smc", **kwargs)
    assert capped["cap"] is True and capped["capping"]["points_stopped_early"] > 0
    assert capped["best_gains"] == full["best_gains"] and capped["best_cost"] == full["best_cost"]
    pairs = zip(capped_res.positions, full_res.positions, strict=True)
    assert all(np.array_equal(a, b) for a, b in pairs)


def test_the_held_out_draw_is_the_robust_study_of_the_same_seed():
    config = smcsim.load("vdp-track", VDP)
    env = Envelope(VARY, 2, holdout=5, holdout_seed=11)
    report, _, problem = tune(
        config, "pid-smc", params=PARAMS, particles=6, iters=3, envelope=env, validation=[]
    )
    holdout = report["holdout"]
    assert holdout["holdout_seed"] == 11 and set(holdout["gains"]) == {"tuned", "paper"}
    tuned = holdout["gains"]["tuned"]
    assert tuned["samples"] == 10  # five per delay cell
    study = Study("vdp-track", {**VDP, **report["best_gains"]}, ("pid-smc",), VARY, 5, 11)
    outcome = run_study(study)
    primary = config.scenario.primary_metric
    again = summarize(outcome.rows, outcome.design, ("pid-smc",), primary)["pid-smc"]
    for key in ("success_rate", "success_rate_95ci", "statuses", "metrics", "worst_sample"):
        assert tuned[key] == again[key], key
    # the risk cost over the draw is the tuning cost (ISE) of those samples
    ise = [r["ise"] for r in outcome.rows]
    assert tuned["risk_cost"] == pytest.approx(np.mean(ise), rel=1e-9)
    # the price of robustness: both gain sets on the nominal plant
    assert set(report["nominal_cost"]) == {"tuned", "paper"}
    assert (
        report["nominal_cost"]["tuned"]
        == problem.score(np.array([[report["best_gains"][n] for n in PARAMS]]), [{}])[0]
    )
    # a caller that judges the defaults itself leaves them out: the same tuned verdict
    alone, _, _ = tune(
        config,
        "pid-smc",
        params=PARAMS,
        particles=6,
        iters=3,
        envelope=env,
        validation=[],
        judge_defaults=False,
    )
    assert set(alone["holdout"]["gains"]) == {"tuned"}
    assert alone["holdout"]["gains"]["tuned"] == tuned
    assert Envelope(VARY, 2).held_out_seed(3) != 3


def test_every_backend_scores_a_population_bit_for_bit_alike():
    problem = _problem("cvar:0.5")
    values = _points(9)
    bound = problem.score(values) * np.linspace(0.5, 1.5, 9)
    local = problem.score(values, bound=bound)
    for backend in (Backend(workers=2), Backend(dask_local=2)):
        other = _problem("cvar:0.5")
        with Evaluator(other, backend) as evaluator:
            np.testing.assert_array_equal(evaluator(values, bound), local)
            np.testing.assert_array_equal(evaluator(values), problem.score(values))
        assert other.evaluations == 2 * 9 * 6


def _long_problem() -> tuple[TuningProblem, np.ndarray, np.ndarray]:
    """60 s runs on 40 plants in the Python loop (a delay that splits a period): about 3.5 s
    for eight points here, long enough for a kill to land in the middle of a block. The
    problem, the points and their costs here."""
    config = smcsim.load("vdp-track", {**VDP, "duration": 60.0, "delay_steps": 1})
    config, cases = plant_cases(config, "pid-smc", Envelope(VARY, 20), 4)
    problem = TuningProblem(config, "pid-smc", Space.make(PARAMS), cases)
    values = _points(8)
    expected = problem.score(values)
    return TuningProblem(config, "pid-smc", Space.make(PARAMS), cases), values, expected


def _kill_while_scoring(ev: Evaluator, values: np.ndarray, pid: int) -> np.ndarray:
    """Score ``values`` on ``ev`` and SIGKILL worker process ``pid`` while the blocks run."""
    result = {}
    worker = threading.Thread(target=lambda: result.update(costs=ev(values)))
    worker.start()
    time.sleep(0.8)
    assert worker.is_alive(), "the kill must land while the blocks run"
    os.kill(pid, signal.SIGKILL)
    worker.join(timeout=120)
    return result["costs"]


def test_a_lost_worker_process_is_replaced_and_its_blocks_run_again():
    problem, values, expected = _long_problem()
    with Evaluator(problem, Backend(workers=2)) as ev:
        ev(values[:4])  # both workers are up
        # killed while idle: the next iteration finds the pool broken and starts another
        os.kill(next(iter(ev._conn.pool._processes)), signal.SIGKILL)
        time.sleep(0.5)
        np.testing.assert_array_equal(ev(values), expected)
        assert ev.retried == 4  # all four blocks went to the new pool
        costs = _kill_while_scoring(ev, values, next(iter(ev._conn.pool._processes)))
        assert ev.retried > 4
        np.testing.assert_array_equal(costs, expected)


def test_a_lost_dask_worker_is_rescheduled_not_a_lost_run():
    problem, values, expected = _long_problem()
    with Evaluator(problem, Backend(dask_local=2)) as ev:
        ev(values[:4])  # both workers are up and have built the problem
        pid = next(iter(ev._conn.client.run(os.getpid).values()))
        np.testing.assert_array_equal(_kill_while_scoring(ev, values, pid), expected)


def _argv(tmp_path, name, *extra):
    return [
        sys.executable,
        "-m",
        "smcsim.cli",
        "tune",
        "vdp-track",
        "--set",
        "duration=3",
        "noise_x1=2e-3",
        "--params",
        "kp,kd,k",
        "--particles",
        "10",
        "--iters",
        "10",
        "--seed",
        "5",
        "--vary",
        *VARY,
        "--samples",
        "2",
        "--risk",
        "cvar:0.5",
        "--holdout",
        "6",
        "--json",
        str(tmp_path / name),
        *extra,
    ]


def test_a_killed_robust_tuning_run_resumes_to_the_same_result(tmp_path):
    ck = tmp_path / "ck.npz"
    whole = subprocess.run(_argv(tmp_path, "whole.json"), capture_output=True, text=True)
    assert whole.returncode == 0, whole.stderr
    logged = kill_after(
        _argv(tmp_path, "killed.json", "--checkpoint", str(ck), "--workers", "2"), ck, 3
    )
    assert not (tmp_path / "killed.json").exists()
    assert 3 <= logged < 10, "the run must be killed mid-way"
    resumed = subprocess.run(
        _argv(tmp_path, "resumed.json", "--checkpoint", str(ck), "--resume"),
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0, resumed.stderr
    a = json.loads((tmp_path / "whole.json").read_text())
    b = json.loads((tmp_path / "resumed.json").read_text())
    assert b["replayed_iterations"] == logged
    for key in ("best_gains", "best_cost", "history", "holdout", "nominal_cost", "evaluations"):
        assert a[key] == b[key], key


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--holdout", "50"], "--holdout needs --vary"),
        (["--gains", "x.json"], "--gains needs --vary"),
        (["--vary", "true_damping=*0.5:1.5"], "--samples is needed"),
        (["--vary", "true_damping=*0.5:1.5", "--samples", "0"], "--samples must be"),
        (["--vary", "nope=1:2", "--samples", "2"], "unknown parameter 'nope'"),
        (["--vary", "true_damping=1", "--case", "x0=0.1"], "give --case or --vary"),
        (["--risk", "cvar:2"], "--risk cvar:Q needs"),
        (["--vary", "true_damping=1", "--holdout", "0"], "--holdout must be"),
        (["--workers", "2", "--dask-local", "2"], "not both"),
    ],
)
def test_robust_tuning_errors_are_one_line_before_any_run(extra, message, capsys, tmp_path):
    out = tmp_path / "t.json"
    code = main(["tune", "vdp-track", "--iters", "1", "--json", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_robust_tuning_cli_prints_the_held_out_table_and_writes_the_trace(tmp_path, capsys):
    out, rrd = tmp_path / "t.json", tmp_path / "t.rrd"
    args = ["tune", "vdp-track", "--set", "duration=3", "--params", "kp,kd,k"]
    args += ["--particles", "6", "--iters", "4", "--vary", *VARY, "--samples", "2"]
    args += ["--holdout", "4", "--holdout-every", "2", "--json", str(out), "--rrd", str(rrd)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "held-out draw: 4 plants per cell" in text and "cost (nominal plant)" in text
    assert " of 8 (" in text  # the success count of eight held-out plants, with its interval
    report = json.loads(out.read_text())
    assert [h.get("holdout_success") is not None for h in report["history"]] == [
        False,
        True,
        False,
        True,
    ]
    assert rrd.stat().st_size > 0
    # the file's gains compared on the same draw beside the tuned and the paper's
    capsys.readouterr()
    again = [*args[:-4], "--gains", str(out), "--json", str(tmp_path / "u.json")]
    assert main(again) == 0
    report2 = json.loads((tmp_path / "u.json").read_text())
    assert report2["holdout"]["gains"][str(out)]["gains"] == report["best_gains"]


def test_the_held_out_draw_without_its_cost_is_simulated_once(monkeypatch):
    from smcsim.tuning import problem as tuning_problem
    from smcsim.tuning.robust import holdout_report

    config = smcsim.load("vdp-track", {"duration": 3.0, "transient": 1.0})
    problem = TuningProblem(config, "pid-smc", Space.make(["k"]))
    env = Envelope(("true_stiffness=*0.8:1.2",), None, holdout=6)
    gains = {"tuned": {"k": 3.0}}
    with_cost = holdout_report(problem, "pid-smc", env, 0, gains)[0]["tuned"]
    monkeypatch.setattr(tuning_problem, "simulate_sums", None)  # a cost run would fail
    alone = holdout_report(problem, "pid-smc", env, 0, gains, cost=False)[0]["tuned"]
    assert "risk_cost" in with_cost and "risk_cost" not in alone
    assert alone["successes"] == with_cost["successes"] and alone["samples"] == 6
