"""Robust tuning: the plants a run tunes over and the held-out draw that judges it.

An :class:`Envelope` is a mismatch distribution in the variation syntax of ``smcsim
robust`` (:mod:`smcsim.study.vary`: uniform, grids, lists, relative ``*``) and how many
plants to draw from it. The tuning plants are that study's samples for the tuning seed:
plant ``j`` is sample ``j``, with its values, its noise stream ``(seed, j)`` and its own
initial state where one is varied, and every point of every iteration sees the same
``M`` plants (common random numbers).

The held-out draw is the same study for ``holdout`` samples and another seed, run through
:func:`smcsim.study.run_study`: ``smcsim robust SCENARIO --gains FILE --vary ... --samples
N --seed S`` on the same draw gives the same rows, so the same success rate and interval.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim._validate import check_size
from smcsim.study import Outcome, Study, run_study, summarize
from smcsim.tuning.problem import PENALTY, TuningProblem

__all__ = [
    "HOLDOUT_SEED_OFFSET",
    "Envelope",
    "gain_sets",
    "held_out_study",
    "holdout_report",
    "plant_cases",
    "success_line",
]

HOLDOUT_SEED_OFFSET = 1_000_003  # the default held-out seed: the tuning seed plus this


@dataclass(frozen=True)
class Envelope:
    """``vary`` (``NAME=SPEC`` texts) with ``samples`` draws per cell to tune over, and the
    held-out draw: ``holdout`` samples per cell with ``holdout_seed`` (default: the tuning
    seed plus :data:`HOLDOUT_SEED_OFFSET`), judged every ``holdout_every`` iterations as
    well (0: at the end only)."""

    vary: tuple[str, ...]
    samples: int | None = None
    holdout: int = 200
    holdout_seed: int | None = None
    holdout_every: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "vary", tuple(self.vary))
        if not self.vary:
            raise ValueError("robust tuning needs at least one --vary NAME=SPEC")
        check_size("holdout", self.holdout)
        check_size("holdout_every", self.holdout_every)
        if self.holdout_seed is not None:
            check_size("holdout_seed", self.holdout_seed)

    def held_out_seed(self, seed: int) -> int:
        return seed + HOLDOUT_SEED_OFFSET if self.holdout_seed is None else self.holdout_seed

    def to_json(self, seed: int) -> dict[str, Any]:
        return {
            "vary": list(self.vary),
            "samples": self.samples,
            "seed": seed,
            "holdout": self.holdout,
            "holdout_seed": self.held_out_seed(seed),
        }


def _study(config: sc.ScenarioConfig, controller: str, env: Envelope, n: int | None, seed: int):
    return Study(config.name, sc.overrides_of(config), (controller,), env.vary, n, seed)


def plant_cases(
    config: sc.ScenarioConfig, controller: str, env: Envelope, seed: int
) -> tuple[sc.ScenarioConfig, list[dict[str, Any]]]:
    """The tuning draw: the configuration (its noise seed the draw's) and one case per
    plant, its varied values and its noise stream (every name and value checked first)."""
    study = _study(config, controller, env, env.samples, seed)
    plan = study.design()
    cases = [{**plan.sample(i), "run_index": i} for i in range(plan.size)]
    return study.config(), cases


def held_out_study(
    config: sc.ScenarioConfig, controller: str, env: Envelope, seed: int, gains: Mapping
) -> Study:
    """The held-out study of ``gains`` (a :class:`smcsim.study.Study`, checked)."""
    study = _study(
        config.with_overrides(gains), controller, env, env.holdout, env.held_out_seed(seed)
    )
    study.design()
    return study


def holdout_report(
    problem: TuningProblem,
    controller: str,
    env: Envelope,
    seed: int,
    gains: Mapping[str, Mapping[str, float]],
    run: Callable[[Study], Outcome] = run_study,
    cost: bool = True,
) -> tuple[dict[str, Any], dict[str, Outcome]]:
    """Each named gain set on the held-out draw: success rate and its 95 % Wilson interval,
    status counts, the median / p95 / worst of every metric (a :func:`smcsim.study.summarize`
    entry) and the risk of the tuning cost over the draw (``None`` where any run failed:
    a penalty is counted, never averaged; ``cost=False`` leaves it out, and the draw is
    simulated once instead of twice); with the outcomes, for traces."""
    report: dict[str, Any] = {}
    outcomes: dict[str, Outcome] = {}
    config = problem.config
    for label, values in gains.items():
        study = held_out_study(config, controller, env, seed, values)
        outcome = run(study)
        design = outcome.design
        entry = summarize(outcome.rows, design, (controller,), config.scenario.primary_metric)
        cases = [
            {**design.sample(i), "run_index": i, "seed": study.seed} for i in range(design.size)
        ]
        report[label] = {**entry[controller], "gains": dict(values)}
        if cost:
            row = np.array([[values[n] for n in problem.space.names]])
            risk = float(problem.score(row, cases)[0])
            report[label]["risk_cost"] = risk if risk < PENALTY else None
        outcomes[label] = outcome
    return report, outcomes


def success_line(entry: Mapping[str, Any]) -> str:
    """``S of N (P %, 95 % CI [lo, hi] %)``."""
    lo, hi = entry["success_rate_95ci"]
    return (
        f"{entry['successes']} of {entry['samples']} ({100 * entry['success_rate']:.1f} %, "
        f"95 % CI [{100 * lo:.1f}, {100 * hi:.1f}] %)"
    )


def gain_sets(
    names: Sequence[str],
    best: Mapping[str, float],
    paper: Mapping[str, float],
    others: Mapping[str, Mapping[str, float]] | None = None,
) -> dict[str, dict[str, float]]:
    """The gain sets judged on the held-out draw: tuned, the paper's, then ``others``
    (``ValueError`` for one that lacks a tuned gain)."""
    out = {"tuned": dict(best), "paper": dict(paper)}
    for label, values in (others or {}).items():
        missing = [n for n in names if n not in values]
        if missing:
            raise ValueError(f"--gains {label}: no value for {', '.join(missing)}")
        out[label] = {n: float(values[n]) for n in names}
    return out
