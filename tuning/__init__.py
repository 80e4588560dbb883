"""Offline gain tuning (Section III): the paper's modified PSO and its references.

- :mod:`.optimizers`: ``minimize(cost, bounds, method=...)`` for ``mpso`` (the paper's
  schedules, eqs. 14-16, with subpopulations, random factors, clamping and box handling),
  ``mpso-literal`` (eq. 14 exactly as printed), ``pso`` (eqs. 12-13), ``de`` (scipy) and
  ``cmaes`` (``cma``), each on a whole population per call, seeded.
- :mod:`.problem`: a scenario's gains as a search space and a batched cost (ISE, eq. 17,
  with optional terms; the swing-up time for ``cartpole-swingup``), infeasible points
  penalised, never fatal; held-out validation cases. Given each particle's best as a
  bound, the ISE cost stops a point's runs once it cannot beat it (``cap``: the swarm's
  search is unchanged, far fewer periods are simulated).
- :mod:`.run`: a whole run with checkpoints every iteration and exact resume.
- :mod:`.schedules`: the coefficient schedules of eq. 16 and PSO's stability region
  (``docs/paper.md`` explains why the printed schedule diverges).

This folder is installed as ``smcsim.tuning`` (``package-dir`` in ``pyproject.toml``).
"""

from smcsim.tuning.optimizers import METHODS, OptimizeResult, minimize
from smcsim.tuning.problem import Space, TuningProblem, validation_cases
from smcsim.tuning.run import tune
from smcsim.tuning.schedules import c1_schedule, c2_schedule, inertia_schedule, stability_bound

__all__ = [
    "METHODS",
    "OptimizeResult",
    "Space",
    "TuningProblem",
    "c1_schedule",
    "c2_schedule",
    "inertia_schedule",
    "minimize",
    "stability_bound",
    "tune",
    "validation_cases",
]
