"""A whole tuning run: optimise, checkpoint every iteration, resume, validate, report.

Checkpoints log every population the optimiser evaluated with its costs (an ``.npz``
written atomically after each iteration). Every optimiser here is deterministic for a
seed, so ``resume`` replays the run from the start answering each cost call from the log
(checking that the population is the logged one, bit for bit) and goes on live where
the log ends: a resumed run ends with exactly the result of an uninterrupted one. A
checkpoint of another scenario, controller, optimiser, parameter space, seed or budget
is refused.
"""

from __future__ import annotations

import io
import json
import time
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim._validate import check_callable, check_kind, check_mapping, check_size, check_whole
from smcsim.io import atomic_write_bytes
from smcsim.study import run_study
from smcsim.tuning.optimizers import SWARMS, OptimizeResult, minimize
from smcsim.tuning.parallel import Backend, Connection, Evaluator, make_cost
from smcsim.tuning.problem import PENALTY, Space, TuningProblem, validation_cases
from smcsim.tuning.risk import Risk
from smcsim.tuning.robust import Envelope, gain_sets, holdout_report, plant_cases

__all__ = ["Checkpoint", "tune"]


class Checkpoint:
    """The log of evaluated populations, replayed on resume and saved after each call."""

    def __init__(self, path: str | Path | None, meta: Mapping[str, Any], resume: bool) -> None:
        self.path = Path(path) if path is not None else None
        self.meta = json.loads(json.dumps(dict(meta)))
        self.xs: list[np.ndarray] = []
        self.fs: list[np.ndarray] = []
        self.replayed = 0
        self.loaded = 0  # iterations read from an earlier run's checkpoint
        if resume:
            if self.path is None:
                raise ValueError("--resume needs --checkpoint PATH")
            if self.path.exists():
                self._load()
                self.loaded = len(self.xs)

    def _load(self) -> None:
        """Read the log, or a one-line ``ValueError`` for any file that is not a whole
        checkpoint (truncated, not an archive, arrays missing or of the wrong shape); the
        file is only read."""
        try:
            with np.load(self.path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                count = int(data["count"])
                self.xs = [np.asarray(data[f"x{k}"], dtype=np.float64) for k in range(count)]
                self.fs = [np.asarray(data[f"f{k}"], dtype=np.float64) for k in range(count)]
            if not isinstance(meta, dict):
                raise ValueError("its meta is not a mapping")
        except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as err:
            why = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise ValueError(
                f"--checkpoint {self.path}: not a readable tuning checkpoint ({why}); "
                "it was left as it is"
            ) from None
        diff = [k for k in self.meta if meta.get(k) != self.meta[k]]
        if diff:
            k = diff[0]
            raise ValueError(
                f"--checkpoint {self.path} is from another run: its {k} is {meta.get(k)!r}, "
                f"this run's is {self.meta[k]!r}"
            )
        dims = len(self.meta.get("params", ()))
        for k, (x, f) in enumerate(zip(self.xs, self.fs, strict=True)):
            if x.ndim != 2 or x.shape[1] != dims or f.shape != (x.shape[0],):
                raise ValueError(
                    f"--checkpoint {self.path}: iteration {k} has points {x.shape} and costs "
                    f"{f.shape}, expected (n, {dims}) and (n,); it was left as it is"
                )

    @property
    def logged(self) -> int:
        return len(self.xs)

    def wrap(self, cost: Callable[..., np.ndarray]) -> Callable[..., np.ndarray]:
        def logged_cost(x: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
            if self.replayed < len(self.xs):
                expected = self.xs[self.replayed]
                if expected.shape != x.shape or not np.array_equal(expected, x):
                    raise ValueError(
                        f"--checkpoint {self.path}: iteration {self.replayed} does not replay "
                        "(the code or the options changed since it was written)"
                    )
                f = self.fs[self.replayed]
                self.replayed += 1
                return f.copy()
            f = np.asarray(cost(x) if bound is None else cost(x, bound), dtype=np.float64)
            self.xs.append(x.copy())
            self.fs.append(f.copy())
            self.replayed += 1
            self._save()
            return f

        return logged_cost

    def _save(self) -> None:
        if self.path is None:
            return
        arrays = {f"x{k}": x for k, x in enumerate(self.xs)}
        arrays.update({f"f{k}": f for k, f in enumerate(self.fs)})
        buf = io.BytesIO()
        np.savez(buf, meta=json.dumps(self.meta), count=len(self.xs), **arrays)
        atomic_write_bytes(self.path, buf.getvalue(), "--checkpoint")


def _in_box(problem: TuningProblem, space: Space, gains: dict, row: np.ndarray) -> bool:
    """Whether the gains are feasible and inside the search box."""
    z = space.point(gains)
    inside = np.all((z >= space.box[:, 0]) & (z <= space.box[:, 1]))
    return bool(problem.feasible(row)[0] and inside)


def _held_out(name: str, costs: Sequence[float]) -> dict[str, Any]:
    """Held-out costs as counts and a mean over the runs that completed: ``NAME_failed``
    cases whose run could not run, diverged or left its track (a penalty), ``NAME_mean``
    over the others (``None`` where none completed), never a mean of penalties."""
    done = [c for c in costs if c < PENALTY]
    return {
        f"{name}_failed": len(costs) - len(done),
        f"{name}_mean": float(np.mean(done)) if done else None,
    }


def tune(
    config: sc.ScenarioConfig,
    controller: str,
    *,
    params: Sequence[str],
    method: str = "mpso",
    particles: int = 50,
    iters: int = 90,
    subpops: int | None = None,
    seed: int = 0,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    log: Sequence[str] | None = None,
    preset: str | None = None,
    cases: Sequence[Mapping[str, Any]] = ({},),
    validation: Sequence[Mapping[str, Any]] | None = None,
    cost: str = "ise",
    weights: Mapping[str, float] | None = None,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
    cap: bool | None = None,
    risk: str | Risk = "mean",
    envelope: Envelope | None = None,
    compare: Mapping[str, Mapping[str, float]] | None = None,
    backend: Backend | None = None,
    connection: Connection | None = None,
    judge_defaults: bool = True,
    summary: bool = True,
) -> tuple[dict[str, Any], OptimizeResult, TuningProblem]:
    """Tune ``params`` of ``controller`` on ``config``; the report (JSON-ready), the
    optimiser's result and the problem. See :mod:`smcsim.tuning` for the options.

    ``cap``: stop a point's runs once it cannot beat its particle's best (same result,
    fewer simulated periods); ``None`` caps where that is exact (a swarm on cost ``ise``,
    whatever the ``risk``). ``envelope``: tune over plants drawn from a mismatch
    distribution (in place of ``cases``) and judge the tuned gains, the paper's and those
    of ``compare`` (label: gains) on a held-out draw. ``backend``: where the populations
    are scored (the same costs on every backend); ``connection``: that backend's workers
    already started (:class:`~smcsim.tuning.parallel.Connection`), left running after the
    run, for a caller that tunes many times. ``judge_defaults=False`` leaves the paper's
    (the scenario's) gains out of the held-out draw, for a caller that judges them itself;
    ``summary=False`` skips the runs after the search that only the report's summary reads
    (``paper_cost``, ``nominal_cost``: ``None``; ``validation`` must be empty; the held-out
    draw without its ``risk_cost``), for a caller that reads the best gains and cost and
    the held-out success alone.
    """
    sc.check_config(config)
    check_whole(seed, "seed", 0)
    if weights is not None:
        check_mapping(weights, "weights", "cost terms to weights")
    if on_iteration is not None:
        check_callable(on_iteration, "on_iteration")
    check_kind(judge_defaults, "judge_defaults", bool, "True or False")
    check_kind(summary, "summary", bool, "True or False")
    if not summary and (validation is None or list(validation)):
        raise ValueError("summary=False skips the validation runs: give validation=[]")
    exact = method in SWARMS and cost == "ise"
    if cap and not exact:
        raise ValueError(
            f"capping needs a swarm optimizer ({', '.join(SWARMS)}) and cost ise, "
            f"got {method} and {cost}"
        )
    cap = exact if cap is None else cap
    check_size("particles", particles)
    check_size("iters", iters)
    if subpops is not None and check_size("subpops", subpops) > particles:
        raise ValueError(f"--subpops must be at most --particles ({particles}), got {subpops}")
    space = Space.make(params, bounds, log, preset)
    risk = Risk.parse(risk) if isinstance(risk, str) else risk
    backend = connection.backend if connection is not None else backend or Backend()
    if envelope is not None:
        varied = {spec.partition("=")[0].strip() for spec in envelope.vary}
        tuned_and_varied = [name for name in space.names if name in varied]
        if tuned_and_varied:
            raise ValueError(
                f"--vary {tuned_and_varied[0]}: that gain is tuned (--params); a varied "
                "value would replace the tuned one in every run. Vary plant or loop "
                "parameters, or leave the gain out of --params"
            )
        if list(cases) != [{}]:
            raise ValueError("give --case or --vary, not both: --vary draws the tuning plants")
        config, cases = plant_cases(config, controller, envelope, seed)
    problem = TuningProblem(config, controller, space, list(cases), cost, dict(weights or {}), risk)
    problem.check_population(particles)
    names = list(space.names)
    gain_sets(names, {}, {}, compare)  # every compared gain set is whole, before any run
    meta = {
        "scenario": config.name,
        "parameters": {k: v for k, v in config.values.items() if isinstance(v, str | int | float)},
        "controller": controller,
        "optimizer": method,
        "params": list(space.names),
        "box": space.box.tolist(),
        "particles": particles,
        "iters": iters,
        "subpops": subpops,
        "seed": seed,
        "cost": cost,
        "weights": dict(weights or {}),
        "cases": [dict(c) for c in cases],
        "cap": cap,
        "risk": str(risk),
        "envelope": None if envelope is None else envelope.to_json(seed),
    }
    ck = Checkpoint(checkpoint, meta, resume)
    cost_time = [0.0]
    history: list[dict[str, float]] = []

    incumbent: dict[str, Any] = {"f": np.inf, "x": None}
    every = envelope.holdout_every if envelope is not None else 0

    def judge(values: Mapping[str, Mapping[str, float]]) -> dict[str, Any]:
        # a held-out draw is one engine call per gain set (at most 200 samples a chunk):
        # it runs here, on every CPU, whatever the backend of the tuning
        def run(study):
            return run_study(study, threads=backend.threads)

        assert envelope is not None
        return holdout_report(problem, controller, envelope, seed, values, run, cost=summary)[0]

    with Evaluator(problem, backend, connection) as evaluator:
        score = make_cost(evaluator)

        def timed(z: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
            t0 = time.perf_counter()
            f = score(z, bound)
            cost_time[0] += time.perf_counter() - t0
            return f

        logged = ck.wrap(timed)

        def reporting(z: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
            f = logged(z, bound)
            finite = f[f < PENALTY]
            k = int(np.argmin(f))
            if f[k] < incumbent["f"]:
                incumbent.update(f=float(f[k]), x=np.array(z[k], dtype=np.float64))
            entry: dict[str, Any] = {
                "iteration": len(history),
                "best": float(min(np.min(f), history[-1]["best"] if history else np.inf)),
                "mean": float(np.mean(finite)) if finite.size else float("nan"),
            }
            if every and (len(history) + 1) % every == 0:
                gains = dict(zip(names, space.values(incumbent["x"])[0].tolist(), strict=True))
                entry["holdout_success"] = judge({"tuned": gains})["tuned"]["success_rate"]
            history.append(entry)
            if on_iteration is not None:
                on_iteration(entry)
            return f

        start = time.perf_counter()  # the search itself: a cluster's start-up is not in it
        res = minimize(
            reporting,
            space.box,
            method=method,
            particles=particles,
            iters=iters,
            seed=seed,
            subpops=subpops,
            cap=cap,
        )
        wall = time.perf_counter() - start
        best = dict(zip(names, space.values(res.x)[0].tolist(), strict=True))
        paper = {name: float(config[name]) for name in names}
        holdout = None
        if envelope is not None:
            judged = gain_sets(names, best, paper, compare)
            if not judge_defaults:
                del judged["paper"]
            holdout = {**envelope.to_json(seed), "gains": judge(judged)}
        retried = evaluator.retried
    simulated, periods = problem.periods_simulated, problem.periods_started
    paper_row = np.array([[paper[n] for n in space.names]])
    best_row = np.array([[best[n] for n in space.names]])
    held_out = list(validation if validation is not None else validation_cases(config))
    per_case_best = [float(problem.score(best_row, [c])[0]) for c in held_out]
    per_case_paper = [float(problem.score(paper_row, [c])[0]) for c in held_out]
    report = {
        **meta,
        "best_gains": best,
        "best_cost": float(res.fun),
        "penalty": PENALTY,  # a cost at or above this is a run that failed, not a measure
        "paper_gains": paper,
        "paper_cost": float(problem.score(paper_row)[0]) if summary else None,
        # the price of robustness: each gain set on the nominal plant alone
        "nominal_cost": {
            "tuned": float(problem.score(best_row, [{}])[0]),
            "paper": float(problem.score(paper_row, [{}])[0]),
        }
        if summary
        else None,
        "paper_in_box": _in_box(problem, space, paper, paper_row),
        "history": [
            {**h, "spread": float(r["spread"]), "evaluations": int(r["evaluations"])}
            for h, r in zip(history, res.history, strict=True)
        ],
        "validation": {
            "cases": held_out,
            "best": per_case_best,
            "paper": per_case_paper,
            **_held_out("best", per_case_best),
            **_held_out("paper", per_case_paper),
        },
        "primary_metric": config.scenario.primary_metric,
        "holdout": holdout,
        "backend": backend.describe(),
        "blocks_retried": retried,
        "evaluations": res.nfev,
        "episodes": problem.evaluations,
        "capping": {
            "enabled": cap,
            "points_stopped_early": problem.stopped_points,
            "periods_simulated_fraction": simulated / periods if periods else None,
        },
        "status": res.status,
        "wall_time_s": wall,
        "replayed_iterations": ck.loaded,
        "optimizer_time_fraction": max(0.0, (wall - cost_time[0]) / wall) if wall > 0 else 0.0,
    }
    return report, res, problem
