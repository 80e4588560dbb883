"""Gain tuning: optimisers, the batched cost, checkpoints that survive a kill, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from helpers import kill_after

import smcsim
from smcsim.cli import main
from smcsim.tuning import (
    METHODS,
    Space,
    TuningProblem,
    c1_schedule,
    c2_schedule,
    inertia_schedule,
    minimize,
    tune,
)
from smcsim.tuning.problem import DIVERGED, INFEASIBLE


def sphere(x):
    return np.sum((x - 0.3) ** 2, axis=1)


def rosenbrock(x):
    return np.sum(100 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2, axis=1)


# method: (sphere tolerance in 4-D, Rosenbrock tolerance in 2-D) at the paper's budget
TOLERANCES = {
    "pso": (1e-6, 1e-4),
    "de": (1e-8, 1e-8),
    "cmaes": (1e-12, 1e-12),
    "mpso": (0.2, 0.05),  # the printed schedules: a poor optimiser, as the paper's C2 predicts
}


@pytest.mark.parametrize("method", list(TOLERANCES))
def test_each_optimiser_reaches_the_minimum(method):
    sphere_tol, rosen_tol = TOLERANCES[method]
    res = minimize(sphere, [[-5, 5]] * 4, method=method, seed=1)
    assert res.fun < sphere_tol and res.nfev <= 50 * 90
    res = minimize(rosenbrock, [[-5, 5]] * 2, method=method, seed=1)
    assert res.fun < rosen_tol and res.nfev <= 50 * 90
    if rosen_tol < 1e-3:
        np.testing.assert_allclose(res.x, [1.0, 1.0], atol=0.05)


@pytest.mark.parametrize("method", METHODS)
def test_same_seed_same_result_and_no_global_random_state(method):
    np.random.seed(123)  # noqa: NPY002
    before = np.random.random()  # noqa: NPY002
    np.random.seed(123)  # noqa: NPY002
    a = minimize(rosenbrock, [[-2, 2]] * 3, method=method, seed=7, particles=20, iters=15)
    assert np.random.random() == before  # noqa: NPY002
    b = minimize(rosenbrock, [[-2, 2]] * 3, method=method, seed=7, particles=20, iters=15)
    c = minimize(rosenbrock, [[-2, 2]] * 3, method=method, seed=8, particles=20, iters=15)
    assert a.fun == b.fun and np.array_equal(a.x, b.x)
    assert [h["best"] for h in a.history] == [h["best"] for h in b.history]
    assert not np.array_equal(a.x, c.x)
    assert a.history[-1]["best"] == a.fun and a.nfev <= 20 * 15


@pytest.mark.parametrize("iters", [12, 90])
def test_the_swarm_uses_the_paper_schedules_per_iteration(iters):
    """Two particles in their own subpopulations, a cost that never improves after the
    first evaluation: pbest = gbest = x0 and eq. 14 as printed is the recurrence
    v_{k+1} = w_k v_k + (C1_k + C2_k) (x0 - x_k), with eq. 16's schedules at iteration k.
    A run of ``iters`` iterations is the initial population and ``iters - 1`` updates, at
    schedule indices 0 .. iters - 2 (a 90-iteration run ends at w_88, C1_88, C2_88)."""
    seen = []

    def worse_and_worse(x):
        seen.append(x.copy())
        return np.full(x.shape[0], float(len(seen)))

    minimize(
        worse_and_worse,
        [[-1, 1]],
        method="mpso-literal",
        seed=0,
        particles=2,
        subpops=2,
        regroup=0,
        iters=iters,
    )
    assert len(seen) == iters
    xs = np.array(seen)[:, :, 0]  # (iterations, particles)
    x0, v = xs[0], xs[1] - xs[0]  # the first move is v0 (x = pbest there)
    x = xs[1]
    for k in range(1, len(xs) - 1):
        v = inertia_schedule(k, iters) * v + (c1_schedule(k) + c2_schedule(k)) * (x0 - x)
        x = x + v
        np.testing.assert_allclose(xs[k + 1], x, rtol=1e-12, atol=1e-12 * np.abs(x).max())
    assert k == iters - 2


def test_the_printed_mpso_diverges_on_a_stagnation_test():
    """Every particle's best and the swarm's best stuck at 0 (a flat cost with its minimum
    there): eq. 14 as printed is a linear recurrence that grows once C1 + C2 > 2 (1 + w)."""

    def stuck_at_zero(x):  # any move away from 0 is worse than 0, which is never sampled
        return 1.0 + np.sum(np.abs(x), axis=1)

    lit = minimize(stuck_at_zero, [[-1, 1]] * 2, method="mpso-literal", seed=0, iters=90)
    spread = [h["position_spread"] for h in lit.history]
    assert spread[-1] > 1e6 * spread[0]  # the swarm oscillates with growing amplitude
    w = inertia_schedule(np.arange(90), 90)
    unstable = c1_schedule(np.arange(90)) + c2_schedule(np.arange(90)) > 2 * (1 + w)
    assert unstable[29:].all() and not unstable[:29].any()  # from iteration 29 on


def _spreads(**options) -> np.ndarray:
    def stuck_at_zero(x):
        return 1.0 + np.sum(np.abs(x), axis=1)

    res = minimize(stuck_at_zero, [[-1, 1]] * 2, method="mpso", seed=0, iters=90, **options)
    return np.array([h["position_spread"] for h in res.history])


def test_mpso_is_bounded_by_its_velocity_clamp_not_by_the_random_factors():
    """On the stagnation test our mpso, random factors and all, diverges like the printed
    one once the clamp and the box are off; the clamp alone keeps it bounded, inside a box
    it does not enforce; the box alone only by holding particles at its walls."""
    bare = _spreads(vmax=None, box="none")
    assert bare[-1] > 1e20 * bare[0]
    clamped = _spreads(box="none")
    assert clamped.max() < 1.0  # the box is [-1, 1], off here
    boxed = _spreads(vmax=None)
    assert boxed.max() <= 1.0 + 1e-12  # at most the box's half-width: bounded by its walls


def test_the_literal_mpso_follows_the_global_best_unless_subpopulations_are_asked():
    seen = {}

    def record(name):
        def cost(x):
            seen.setdefault(name, []).append(x.copy())
            return np.sum(x**2, axis=1)

        return cost

    minimize(record("default"), [[-1, 1]] * 2, method="mpso-literal", seed=3, iters=4)
    minimize(record("one"), [[-1, 1]] * 2, method="mpso-literal", seed=3, iters=4, subpops=1)
    minimize(record("five"), [[-1, 1]] * 2, method="mpso-literal", seed=3, iters=4, subpops=5)
    np.testing.assert_array_equal(np.array(seen["default"]), np.array(seen["one"]))
    assert not np.array_equal(np.array(seen["default"]), np.array(seen["five"]))


def test_infeasible_and_diverged_points_are_penalised_not_fatal():
    config = smcsim.load("vdp-track", {"duration": 2.0})
    space = Space.make(["kp", "kd"], bounds={"kp": (-5, 200), "kd": (-5, 5)}, log=[])
    problem = TuningProblem(config, "pid-smc", space)
    rows = np.array([[105.0, 0.8], [105.0, -0.8], [np.nan, 0.8], [105.0, 1e-9]])
    f = problem.score(rows)
    assert np.all(np.isfinite(f))
    assert f[0] < 1.0  # a good point
    assert f[1] == INFEASIBLE and f[2] == INFEASIBLE  # Kd <= 0: a singular surface; NaN
    assert DIVERGED <= f[3] < INFEASIBLE or f[3] < 1e16
    assert np.all(f[0] < f[1:])


def test_the_paper_box_cannot_hold_the_papers_gains():
    config = smcsim.load("vdp-track", {"duration": 1.0})
    report, _, _ = tune(
        config,
        "pid-smc",
        params=["kp", "ki", "kd", "k", "ksc"],
        preset="paper",
        particles=6,
        iters=2,
        validation=[],
    )
    assert report["paper_in_box"] is False  # Kp = 105 and k = 35 lie outside [-5, 5]
    default, _, _ = tune(
        config,
        "pid-smc",
        params=["kp", "ki", "kd", "k", "ksc"],
        particles=6,
        iters=2,
        validation=[],
    )
    assert default["paper_in_box"] is True


def test_a_short_tuning_run_beats_the_papers_gains_held_out_too():
    config = smcsim.load("vdp-track", {"duration": 10.0})
    report, res, _ = tune(
        config, "pid-smc", params=["kp", "ki", "kd", "k", "ksc"], particles=20, iters=15, seed=2
    )
    assert report["best_cost"] < report["paper_cost"]
    assert report["validation"]["best_mean"] < report["validation"]["paper_mean"]
    assert res.nfev == 20 * 15 and len(report["history"]) == 15
    assert [h["best"] for h in report["history"]] == sorted(
        [h["best"] for h in report["history"]], reverse=True
    )


def test_resume_equals_uninterrupted_in_process(tmp_path):
    config = smcsim.load("vdp-track", {"duration": 2.0})
    kwargs = dict(params=["kp", "kd"], particles=8, iters=6, seed=4, validation=[])
    whole, _, _ = tune(config, "pid-smc", method="pso", **kwargs)
    ck = tmp_path / "ck.npz"
    calls = []

    def stop_after_three(entry):
        calls.append(entry)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tune(
            config, "pid-smc", method="pso", checkpoint=ck, on_iteration=stop_after_three, **kwargs
        )
    resumed, _, _ = tune(config, "pid-smc", method="pso", checkpoint=ck, resume=True, **kwargs)
    assert resumed["replayed_iterations"] == 3
    assert resumed["best_gains"] == whole["best_gains"]
    assert resumed["history"] == whole["history"]
    with pytest.raises(ValueError, match="from another run: its optimizer"):
        tune(config, "pid-smc", method="mpso", checkpoint=ck, resume=True, **kwargs)
    with pytest.raises(ValueError, match="from another run: its scenario"):
        tune(
            smcsim.load("tank-leak", {"duration": 10.0}),
            "pid-smc",
            method="pso",
            checkpoint=ck,
            resume=True,
            **kwargs,
        )


def _tune_argv(tmp_path, name, *extra):
    return [
        sys.executable,
        "-m",
        "smcsim.cli",
        "tune",
        "vdp-track",
        "--set",
        "duration=3",
        "--particles",
        "10",
        "--iters",
        "12",
        "--seed",
        "5",
        "--json",
        str(tmp_path / name),
        *extra,
    ]


def test_a_killed_tuning_run_resumes_to_the_same_result(tmp_path):
    ck = tmp_path / "ck.npz"
    whole = subprocess.run(
        _tune_argv(tmp_path, "whole.json"), capture_output=True, text=True, timeout=600
    )
    assert whole.returncode == 0, whole.stderr
    logged = kill_after(_tune_argv(tmp_path, "killed.json", "--checkpoint", str(ck)), ck, 4)
    assert not (tmp_path / "killed.json").exists()
    assert 4 <= logged < 12, "the run must be killed mid-way"
    resumed = subprocess.run(
        _tune_argv(tmp_path, "resumed.json", "--checkpoint", str(ck), "--resume"),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert resumed.returncode == 0, resumed.stderr
    a = json.loads((tmp_path / "whole.json").read_text())
    b = json.loads((tmp_path / "resumed.json").read_text())
    assert b["replayed_iterations"] == logged
    for key in ("best_gains", "best_cost", "history", "validation", "evaluations"):
        assert a[key] == b[key], key


def test_tune_cli_json_and_gains_file(tmp_path, capsys):
    out = tmp_path / "t.json"
    argv = [
        "tune",
        "vdp-track",
        "--set",
        "duration=2",
        "--particles",
        "6",
        "--iters",
        "3",
        "--params",
        "kp,kd",
        "--bounds",
        "kp=50:200",
        "--json",
        str(out),
    ]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert set(data["best_gains"]) == {"kp", "kd"} and 50 <= data["best_gains"]["kp"] <= 200
    for key in ("best_cost", "history", "validation", "evaluations", "wall_time_s"):
        assert key in data
    assert {"best", "mean", "spread"} <= set(data["history"][0])
    capsys.readouterr()
    assert (
        main(
            [
                "run",
                "vdp-track",
                "--set",
                "duration=2",
                "--gains",
                str(out),
                "--json",
                str(tmp_path / "r.json"),
            ]
        )
        == 0
    )
    params = json.loads((tmp_path / "r.json").read_text())["parameters"]
    assert params["kp"] == data["best_gains"]["kp"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--params", "kp,bogus"], "cannot tune bogus"),
        (["--bounds", "kp=3"], "--bounds kp= expects lo:hi"),
        (["--bounds", "kp=5:1"], "bounds of kp must be finite with low < high"),
        (["--resume"], "--resume needs --checkpoint"),
        (["--checkpoint", "/nonexistent/ck.npz"], "--checkpoint /nonexistent/ck.npz: folder"),
        (["--optimizer", "mpso", "--subpops", "0"], "subpops must be"),
    ],
)
def test_tune_errors_are_one_line(argv, message, capsys):
    code = main(
        ["tune", "vdp-track", "--set", "duration=1", "--particles", "4", "--iters", "2", *argv]
    )
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err and len(err.strip().splitlines()) == 1


def test_tune_rrd_holds_cost_curves_swarm_and_best_run(tmp_path, capsys):
    from rerun.chunk import RrdReader

    path = tmp_path / "t.rrd"
    assert (
        main(
            [
                "tune",
                "vdp-track",
                "--set",
                "duration=1",
                "--particles",
                "5",
                "--iters",
                "3",
                "--params",
                "kp,kd,k",
                "--rrd",
                str(path),
            ]
        )
        == 0
    )
    paths = {c.entity_path for c in RrdReader(str(path)).stream().to_chunks()}
    assert {"/tuning/cost/best", "/tuning/cost/mean", "/tuning/swarm"} <= paths
    assert "/states/tuned-pid-smc/output" in paths


def test_swingup_tuning_scores_the_swingup_time():
    config = smcsim.load("cartpole-swingup", {"duration": 6.0, "transient": 4.0})
    space = Space.make(["swing_energy_gain", "k"])
    problem = TuningProblem(config, "swingup", space, cost="swingup")
    rows = np.array([[500.0, 5.0], [500.0, 35.0], [1e-3 + 5.0, 5.0]])
    f = problem.score(rows)
    assert 1.0 < f[0] < 2.2  # the default swing-up: up in about 1.6 s
    assert f[1] >= 2 * 6.0  # the paper's k = 35 loses the pole: a failure ranks below
    assert f[2] > f[0]
    report, _, _ = tune(
        config,
        "swingup",
        params=["swing_energy_gain", "k"],
        cost="swingup",
        bounds={"swing_energy_gain": (300, 800), "k": (2, 8)},
        particles=4,
        iters=2,
        validation=[],
    )
    assert report["best_cost"] < 2.5 and report["evaluations"] == 8


def test_no_summary_skips_the_runs_after_the_search_and_finds_the_same_gains(monkeypatch):
    from smcsim.tuning import problem as tuning_problem

    calls = []
    summed = tuning_problem.simulate_sums

    def counted(spec, *args, **kwargs):
        calls.append(spec.n)
        return summed(spec, *args, **kwargs)

    monkeypatch.setattr(tuning_problem, "simulate_sums", counted)
    config = smcsim.load("vdp-track", {"duration": 2.0})
    kwargs = dict(params=["k", "ksc"], particles=4, iters=2, validation=[], seed=3)
    full, _, _ = tune(config, "pid-smc", **kwargs)
    full_calls, calls[:] = list(calls), []
    lean, _, _ = tune(config, "pid-smc", summary=False, **kwargs)
    assert lean["best_gains"] == full["best_gains"] and lean["best_cost"] == full["best_cost"]
    assert lean["paper_cost"] is None and lean["nominal_cost"] is None
    assert full["paper_cost"] is not None
    # the search's calls alike; after it, the paper's gains on the case, then each gain
    # set on the nominal plant: three runs of one
    assert full_calls[: len(calls)] == calls
    assert full_calls[len(calls) :] == [1, 1, 1]


def test_the_default_search_space_holds_only_gains_the_controller_reads():
    # the swing-up's k is the PID-SMC's reaching gain after capture: behind the LQR it
    # would be a dimension of the search that changes nothing
    from smcsim.tuning.problem import default_params

    swingup = smcsim.load("cartpole-swingup")
    assert "k" in default_params("swingup", swingup)
    behind_lqr = default_params("swingup", swingup.with_overrides({"balance_law": "lqr"}))
    assert "k" not in behind_lqr and "swing_energy_gain" in behind_lqr
    assert default_params("pid-smc", smcsim.load("cartpole-balance")) == (
        "kp",
        "ki",
        "kd",
        "k",
        "ksc",
    )
