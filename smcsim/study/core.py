"""A robustness study: its definition, the tasks it splits into and one task's rows.

A :class:`Study` is plain data (a scenario with overrides, controllers, variations,
samples, seed, chunk size), so that a worker process or a Dask worker rebuilds the
same :class:`~smcsim.study.vary.Design` from it and runs any task on its own. A task is
one controller on one chunk of consecutive samples; within it, samples that share every
value that cannot vary per run (control period, integrator, ...) are one batched engine
call with per-run true plants, delays, noise streams and initial states. The chunks are
fixed by the study, not by the worker count, so every backend computes the same rows.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim._validate import check_size
from smcsim.adapters.external import POLICY, check_policy, policy_setup
from smcsim.sim.engine import simulate
from smcsim.study.vary import Design, design, parse_variation, plain
from smcsim.threads import budget as threads_budget

__all__ = [
    "MAX_STUDY_ROWS",
    "Study",
    "Task",
    "build_setup",
    "controller_config",
    "run_task",
    "sample_run",
]

MAX_STUDY_ROWS = 1_000_000  # result rows (samples x controllers) a study holds in memory


@dataclass(frozen=True)
class Task:
    controller: str
    chunk: int


@dataclass(frozen=True)
class Study:
    """Everything that defines a study's samples and results."""

    scenario: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    controllers: tuple[str, ...] = ()
    vary: tuple[str, ...] = ()
    samples: int | None = None
    seed: int = 0
    chunk: int = 200

    def __post_init__(self) -> None:
        object.__setattr__(self, "overrides", dict(self.overrides))
        object.__setattr__(self, "controllers", tuple(self.controllers))
        object.__setattr__(self, "vary", tuple(self.vary))
        check_size("chunk", self.chunk)
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"--seed must be a whole number >= 0, got {self.seed}")

    def config(self) -> sc.ScenarioConfig:
        """The scenario with the overrides, and the study's seed as the noise seed."""
        return sc.load(self.scenario, {**self.overrides, "seed": self.seed})

    def design(self) -> Design:
        config = self.config()
        if not self.controllers:
            raise ValueError("a study needs at least one --controller")
        sc.check_judged(config, "a study measures success")
        runs = []
        for name in self.controllers:
            if name.startswith(POLICY):  # loaded, built and asked for an action
                check_policy(config, name.removeprefix(POLICY))
            runs.append(controller_config(config, name))  # checks a library name
        variations = tuple(parse_variation(text, config) for text in self.vary)
        sc.check_gains_read(runs, [*sc.overrides_of(config), *(v.name for v in variations)])
        plan = design(variations, self.samples, self.seed)
        rows = plan.size * len(self.controllers)
        if rows > MAX_STUDY_ROWS:
            raise ValueError(
                f"the study has {plan.size} samples x {len(self.controllers)} controllers = "
                f"{rows} result rows, held in memory (about 3 kB each); at most "
                f"{MAX_STUDY_ROWS:,}: split it into several studies"
            )
        return plan

    def tasks(self, size: int) -> list[Task]:
        chunks = -(-size // self.chunk)
        return [Task(c, k) for c in self.controllers for k in range(chunks)]

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self) | {
            "controllers": list(self.controllers),
            "vary": list(self.vary),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Study:
        return cls(**{f.name: data[f.name] for f in dataclasses.fields(cls) if f.name in data})


def controller_config(config: sc.ScenarioConfig, name: str) -> tuple[sc.ScenarioConfig, str]:
    """A controller name as a study takes it: the library's (``swingup+LAW`` included,
    :func:`smcsim.scenarios.resolve_controller`), or ``policy:module:factory``, a user's
    policy (:mod:`smcsim.adapters.external`; :meth:`Study.design` checks it)."""
    if isinstance(name, str) and name.startswith(POLICY):
        return config, name
    return sc.resolve_controller(config, name)


def build_setup(
    config: sc.ScenarioConfig, name: str, *, n: int = 1, batch: Mapping | None = None
) -> sc.Setup:
    """:func:`smcsim.scenarios.build` for a resolved controller name, a policy's included."""
    if name.startswith(POLICY):
        return policy_setup(config, name.removeprefix(POLICY), n=n, batch=batch)
    return sc.build(config, name, n=n, batch=batch)


def _groups(config: sc.ScenarioConfig, design: Design, ids: np.ndarray):
    """Runs ``ids`` split by the values that cannot vary per run: (overrides, ids, batch)."""
    schema = config.scenario.schema()
    per_run = [k for k in design.values if schema[k].batchable]
    fixed = [k for k in design.values if not schema[k].batchable]
    keys = [tuple(plain(design.values[k][i]) for k in fixed) for i in ids]
    for key in dict.fromkeys(keys):
        sel = np.asarray([i for i, kk in zip(ids, keys, strict=True) if kk == key])
        batch = {k: np.asarray(design.values[k][sel], dtype=np.float64) for k in per_run}
        batch["run_index"] = sel.astype(np.float64)
        yield dict(zip(fixed, key, strict=True)), sel, batch


@functools.lru_cache(maxsize=4)
def _design_of(definition: str) -> Design:
    """A study's design, made once per worker process rather than once per task."""
    return Study.from_json(json.loads(definition)).design()


def run_task(
    study: Study | Mapping[str, Any], task: Task, threads: int = 0, design: Design | None = None
) -> list[dict[str, Any]]:
    """The rows of one task: per sample its values, status, every metric and ``success``.

    ``threads``: engine threads of the batch (MuJoCo or compiled loop; 0: all CPUs), and
    the threads of the controller's own compiled work (the swing-up planner's).
    """
    if not isinstance(study, Study):
        study = Study.from_json(study)
    design = design or _design_of(json.dumps(study.to_json(), sort_keys=True))
    config, controller = controller_config(study.config(), task.controller)
    start = task.chunk * study.chunk
    ids = np.arange(start, min(start + study.chunk, design.size))
    rows: dict[int, dict[str, Any]] = {}
    for fixed, sel, batch in _groups(config, design, ids):
        group = config.with_overrides(fixed)
        setup = build_setup(group, controller, n=sel.size, batch=batch)
        spec = setup.spec
        if threads and hasattr(spec.plant, "nthread"):
            spec = dataclasses.replace(spec, plant=dataclasses.replace(spec.plant, nthread=threads))
        with threads_budget(threads):  # the controller's compiled work shares them
            result = simulate(spec, setup.controller)
        for j, i in enumerate(sel):
            metrics = sc.scenario_metrics(group, result, j)
            end = result.time[max(int(result.valid_samples[j]) - 1, 0)]
            rows[int(i)] = {
                "sample": int(i),
                "controller": task.controller,
                "cell": int(design.cell[i]),
                **design.sample(int(i)),
                "status": result.status[j].value,
                "end_time_s": float(end),
                **metrics,
                "success": bool(metrics["success"]),
            }
    return [rows[int(i)] for i in ids]


def sample_run(study: Study, design: Design, controller: str, i: int | None):
    """Sample ``i`` alone (``None``: the nominal run, nothing varied): ``(setup, result)``."""
    config, name = controller_config(study.config(), controller)
    if i is None:
        setup = build_setup(config, name)
    else:
        fixed, _, batch = next(_groups(config, design, np.array([i])))
        setup = build_setup(config.with_overrides(fixed), name, n=1, batch=batch)
    return setup, simulate(setup.spec, setup.controller)


def default_threads(workers: int) -> int:
    """Engine threads per worker so that the workers share the CPUs."""
    return max(1, (os.cpu_count() or 1) // max(1, workers))
