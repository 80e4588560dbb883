"""A scenario's gains as an optimisation problem: search space, batched cost, validation.

:class:`Space` maps the optimiser's box (linear, or ``log10`` for a parameter on a log
scale) to gain values. :class:`TuningProblem` scores a whole population in one batched
engine call per distinct scenario configuration (all particles x all cases of a
configuration at once): no Python runs per particle per physics step.

Cost of one run (``cost="ise"``, the paper's eq. 17): ``ISE`` plus the optional weighted
terms ``reach * reaching_time_s + tv * control_tv + effort * int u^2 dt``; for
``cartpole-swingup`` (``cost="swingup"``) the swing-up time if the run succeeds by the
scenario's criteria, else ``2 duration`` plus the final angle error. Several cases (the
plants of a robust tuning run) make one cost per particle through a risk measure (their
mean by default; :mod:`smcsim.tuning.risk`). Given a ``bound`` per point (an optimiser's
personal best), the ``ise`` cost may stop a point's runs once the risk they have run up is
sure to exceed it (:class:`smcsim.tuning.cap.CostCap`, engine status ``stopped``, checked
20 - 100 times a run; a run that diverges counts its penalty's floor): that point then
costs a lower bound of its risk, still above its bound, so an optimiser that only asks
"better than the bound?" takes exactly the steps it would take on full costs. A point that
cannot be run (a gain outside its parameter's range, e.g. ``Kd <= 0``, so a non-Hurwitz or
singular surface; NaN) costs ``INFEASIBLE``; a run that diverges or leaves its track costs
``DIVERGED`` scaled up by the share of the run it missed. Both are finite and rank below
every run that completed, whose cost is at most ``RUNAWAY^2 * duration`` (< 1e16 here);
they are never an exception.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim._validate import (
    check_kind,
    check_mapping,
    check_range,
    check_whole,
)
from smcsim.control.controllers import (
    CARTPOLE_LQR_KEYS,
    ERROR_LQR_KEYS,
    GAIN_KEYS,
    LAW_GAINS,
    SLIDING_CONTROLLERS,
    reaching_law_of,
)
from smcsim.result import Status
from smcsim.sim.engine import check_trace_size, compiles_whole_loop, simulate_sums
from smcsim.sim.sums import RunSums, swingup_outcome
from smcsim.tuning.cap import CostCap
from smcsim.tuning.risk import Risk

__all__ = [
    "DEFAULT_BOUNDS",
    "DIVERGED",
    "INFEASIBLE",
    "PAPER_BOX",
    "PENALTY",
    "Space",
    "TuningProblem",
    "default_params",
    "validation_cases",
]

# the optional cost terms' weights (see TuningProblem)
WEIGHTS = ("reach", "tv", "effort", "chatter", "ptp", "cart")
INFEASIBLE = 4e18  # a point that cannot run (a gain out of range, NaN, Kd <= 0)
DIVERGED = 1e18  # at least this for a run that diverged or left its track
PENALTY = 1e17  # every penalty is at least this, every completed run's cost far below
# a point stops only once its running cost passes its bound by this relative margin, far
# above the rounding of a sum of nt squares, so its final cost stays above its bound
CAP_MARGIN = 1e-9
# default search ranges (and whether on a log scale) of every tunable gain
DEFAULT_BOUNDS: dict[str, tuple[float, float, bool]] = {
    "kp": (1.0, 1000.0, True),
    "ki": (0.01, 100.0, True),
    "kd": (0.05, 10.0, True),
    "k": (0.1, 200.0, True),
    "ksc": (0.01, 50.0, True),
    "alpha": (0.0, 1.5, False),
    "phi": (0.01, 5.0, True),
    "lam": (0.5, 100.0, True),
    "pid_kp": (0.01, 1000.0, True),
    "pid_ki": (0.01, 1000.0, True),
    "pid_kd": (0.01, 1000.0, True),
    "swing_energy_gain": (5.0, 5000.0, True),
    "swing_cart_kx": (0.1, 30.0, True),
    "swing_cart_kv": (0.1, 30.0, True),
    "swing_lean_kx": (0.01, 1.0, True),
    "swing_lean_kv": (0.01, 1.0, True),
    "swing_lean_ki": (1e-3, 3.0, True),
    # the LQR's weights, relative to one another: the scale of the others is lqr_r's
    "lqr_q_x": (1e-3, 1e4, True),
    "lqr_q_theta": (1e-3, 1e6, True),
    "lqr_q_x_dot": (1e-3, 1e4, True),
    "lqr_q_theta_dot": (1e-3, 1e4, True),
    "lqr_q_x_int": (1e-3, 1e4, True),
    "lqr_q_int": (1e-6, 1e6, True),
    "lqr_q_e": (1e-3, 1e6, True),
    "lqr_q_e_dot": (1e-3, 1e4, True),
    "lqr_r": (1e-6, 1e3, True),
    "st_k1": (0.01, 100.0, True),
    "st_k2": (0.01, 1000.0, True),
    "gao_qt": (0.0, 0.99, False),
    "gao_eps": (0.01, 100.0, True),
}
# the paper's search box, [-5, 5] for every parameter (Section III). It cannot hold the
# paper's own Kp = 105 or k = 35, and half of it is infeasible (negative gains).
PAPER_BOX = (-5.0, 5.0)
# the gains each controller uses, tuned by default
CONTROLLER_PARAMS = {
    "pid-smc": ("kp", "ki", "kd", "k", "ksc"),
    "pid-smc-eq": ("kp", "ki", "kd", "ksc"),
    "smc": ("lam", "ksc"),
    "pid": ("pid_kp", "pid_ki", "pid_kd"),
    "swingup": ("swing_energy_gain", "swing_cart_kx", "swing_cart_kv", "k"),
    # the LQR's weights: those of the scenario's family (cart-pole state, or the error's)
    # (the cart-pole's integral on the cart, lqr_q_x_int, where a task asks for it)
    "lqr": (*CARTPOLE_LQR_KEYS, *ERROR_LQR_KEYS, "lqr_r"),
}


def default_params(controller: str, config: sc.ScenarioConfig | None = None) -> tuple[str, ...]:
    """The gains of ``controller`` tuned by default (on ``config``, those it has and reads,
    :func:`smcsim.scenarios.gains_read`: the swing-up tunes ``k`` only behind a balance
    law that reads it; under its ``reaching_law``, that law's gains in place of the
    controller's own, ``alpha`` left out as in the default)."""
    names = CONTROLLER_PARAMS[controller]
    if config is None:
        return names
    law_name = config.values.get("reaching_law", "default")
    if controller in SLIDING_CONTROLLERS and law_name != "default":
        own = LAW_GAINS[reaching_law_of(controller, {})[0]]
        law = tuple(k for k in LAW_GAINS[law_name] if k != "alpha")
        names = (*(k for k in names if k not in own), *law)
    read = sc.gains_read(config, controller)
    return tuple(
        k for k in names if k in config.values and (read is None or k not in GAIN_KEYS or k in read)
    )


@dataclass(frozen=True)
class Space:
    """``names`` with box ``low, high`` in gain units; ``log`` ones are searched in log10."""

    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    log: np.ndarray

    @classmethod
    def make(
        cls,
        names: Sequence[str],
        bounds: Mapping[str, tuple[float, float]] | None = None,
        log: Sequence[str] | None = None,
        preset: str | None = None,
    ) -> Space:
        """Default ranges, ``preset="paper"`` ([-5, 5], linear), then ``bounds`` and
        ``log`` overrides. ``ValueError`` naming the parameter for a bad one."""
        if isinstance(names, str) or not isinstance(names, Sequence):
            raise TypeError(
                f"params must be a sequence of gain names (['kp', 'k']), got {names!r:.60}"
            )
        if bounds is not None:
            check_mapping(bounds, "bounds", "gain names to (low, high)")
            for name, pair in bounds.items():  # a pair here; its range is checked below
                if isinstance(pair, str) or np.ndim(pair) != 1 or len(pair) != 2:
                    raise TypeError(f"bounds {name} must be a pair (low, high), got {pair!r:.60}")
        if log is not None and (isinstance(log, str) or not isinstance(log, Sequence)):
            raise TypeError(f"log must be a sequence of gain names, got {log!r:.60}")
        bounds, names = dict(bounds or {}), tuple(names)
        if not names:
            raise ValueError("--params names no parameter to tune")
        unknown = [n for n in (*names, *bounds) if n not in DEFAULT_BOUNDS]
        if unknown:
            raise ValueError(
                f"cannot tune {', '.join(unknown)}; tunable: {', '.join(DEFAULT_BOUNDS)}"
            )
        extra = set(bounds) - set(names)
        if extra:
            raise ValueError(f"--bounds names parameters not in --params: {', '.join(extra)}")
        if preset not in (None, "paper"):
            raise ValueError(f"the only bounds preset is 'paper', got {preset!r}")
        lo, hi, lg = [], [], []
        for name in names:
            low, high, is_log = DEFAULT_BOUNDS[name]
            if preset == "paper":
                (low, high), is_log = PAPER_BOX, False
            if name in bounds:
                low, high = bounds[name]
            if log is not None:
                is_log = name in log
            if not (np.isfinite(low) and np.isfinite(high) and low < high):
                raise ValueError(
                    f"bounds of {name} must be finite with low < high, got {low}:{high}"
                )
            if is_log and low <= 0:
                raise ValueError(
                    f"{name} is on a log scale: its lower bound must be > 0, got {low}"
                )
            lo.append(low)
            hi.append(high)
            lg.append(is_log)
        if log is not None and set(log) - set(names):
            raise ValueError(f"--log names parameters not in --params: {set(log) - set(names)}")
        return cls(names, np.array(lo), np.array(hi), np.array(lg, dtype=bool))

    @property
    def box(self) -> np.ndarray:
        """The optimiser's ``(d, 2)`` box (log10 of the range for log parameters)."""
        lo = np.where(self.log, np.log10(np.where(self.log, self.low, 1.0)), self.low)
        hi = np.where(self.log, np.log10(np.where(self.log, self.high, 1.0)), self.high)
        return np.stack([lo, hi], axis=1)

    def values(self, z: np.ndarray) -> np.ndarray:
        """Gain values of optimiser points ``(n, d)``."""
        z = np.atleast_2d(z)
        with np.errstate(over="ignore"):
            return np.where(self.log, 10.0**z, z)

    def point(self, gains: Mapping[str, float]) -> np.ndarray:
        """The optimiser point of named gain values."""
        v = np.array([gains[n] for n in self.names], dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.log, np.log10(v), v)


@dataclass
class TuningProblem:
    """The batched cost of ``params`` of ``controller`` on ``config`` over ``cases``.

    Each case is a dict of parameter overrides (initial states, disturbances, ``true_*``
    errors); batchable ones vary per run inside one engine call, the others make one call
    per distinct configuration. Case ``j`` draws noise stream ``j`` (``run_index``) for
    every point, unless it sets ``run_index`` itself. ``weights``: ``reach``, ``tv``,
    ``effort``, ``chatter`` on the control's total variation after the scenario's
    transient (``control_tv_steady``: the steady chattering, without the sampled
    transient) and ``ptp`` on the error's peak-to-peak over the final success window
    (``final_error_ptp``: a limit cycle the success tolerance allows), ``cart`` on the
    cart's excursion ``int x^2 dt`` (m^2 s, cart-pole only); ``chatter``, ``ptp``, ``cart``
    and ``reach`` count as 0 in the cost cap, which stays exact.

    ``risk`` (:class:`smcsim.tuning.risk.Risk`) makes one cost of a point's costs on the
    cases: their mean (the default), the CVaR of the worst fraction, or the worst. The
    cost cap bounds the risk, and stays exact for each.
    """

    config: sc.ScenarioConfig
    controller: str
    space: Space
    cases: Sequence[Mapping[str, Any]] = ({},)
    cost: str = "ise"
    weights: Mapping[str, float] = field(default_factory=dict)
    risk: Risk = field(default_factory=Risk)
    threads: int = 0  # engine threads per call (0: the engine's default, every CPU)
    evaluations: int = 0
    stopped_points: int = 0  # points whose evaluation stopped at their bound
    periods_simulated: int = 0  # control periods of the problem's own runs, simulated
    periods_started: int = 0  # and in full, of the runs started

    def __post_init__(self) -> None:
        sc.check_config(self.config)
        check_kind(self.controller, "controller", str, "a controller name (a string)")
        if not isinstance(self.space, Space):
            raise TypeError(f"space must be a Space (Space.make), got {type(self.space).__name__}")
        if isinstance(self.cases, str | Mapping) or not isinstance(self.cases, Sequence):
            raise TypeError(f"cases must be a sequence of mappings, got {self.cases!r:.60}")
        for case in self.cases:
            check_mapping(case, "each of cases", "parameter names to values")
        check_mapping(self.weights, "weights", "cost terms to weights")
        check_whole(self.threads, "threads", 0, 1024)
        if isinstance(self.risk, str):
            self.risk = Risk.parse(self.risk)
        if self.cost not in ("ise", "swingup"):
            raise ValueError(f"cost must be ise or swingup, got {self.cost!r}")
        if self.cost == "swingup" and not self.config.scenario.swingup_criteria:
            raise ValueError("cost swingup needs a scenario with swing-up criteria")
        bad = set(self.weights) - set(WEIGHTS)
        if bad:
            raise ValueError(f"unknown cost weights {sorted(bad)}; weights: {', '.join(WEIGHTS)}")
        self.weights = {
            name: float(check_range(w, f"--weights {name}", low=0.0))
            for name, w in self.weights.items()
        }
        if self.weights.get("ptp"):
            sc.check_judged(self.config, "weight ptp weighs the final success window")
        if self.weights.get("cart") and self.config.scenario.plant != "cartpole":
            raise ValueError(
                f"weight cart weighs the cart's excursion: {self.config.name} has no cart"
            )
        for case in self.cases:
            clash = [name for name in self.space.names if name in case]
            if clash:
                raise ValueError(
                    f"--case {clash[0]}={case[clash[0]]}: that gain is tuned; a case that "
                    "sets it would replace the tuned value in its runs"
                )
        self._schema = self.config.scenario.schema()
        self._groups = self._group_cases(self.cases)
        sc.build(self.config, self.controller)  # the controller exists for this scenario

    def definition(self) -> dict[str, Any]:
        """The problem as plain data (JSON-ready), for :meth:`from_definition`."""
        return {
            "scenario": self.config.name,
            "overrides": sc.overrides_of(self.config),
            "controller": self.controller,
            "params": list(self.space.names),
            "cases": [dict(c) for c in self.cases],
            "cost": self.cost,
            "weights": dict(self.weights),
            "risk": str(self.risk),
        }

    @classmethod
    def from_definition(cls, data: Mapping[str, Any]) -> TuningProblem:
        """The problem :meth:`definition` describes (its counters at 0)."""
        return cls(
            sc.load(data["scenario"], data["overrides"]),
            data["controller"],
            Space.make(data["params"]),
            data["cases"],
            data["cost"],
            data["weights"],
            Risk.parse(data["risk"]),
        )

    def _group_cases(
        self, cases: Sequence[Mapping[str, Any]]
    ) -> list[tuple[sc.ScenarioConfig, list[dict[str, Any]]]]:
        """Cases grouped by their non-batchable overrides: one engine call per group."""
        schema = self._schema
        groups: dict[tuple, tuple[sc.ScenarioConfig, list]] = {}
        for number, case in enumerate(cases or ({},)):
            unknown = [k for k in case if k not in schema]
            if unknown:
                raise ValueError(f"unknown case parameter {unknown[0]!r} for {self.config.name}")
            fixed = {k: v for k, v in case.items() if not schema[k].batchable}
            per_run = {k: float(v) for k, v in case.items() if schema[k].batchable}
            # common random numbers: every point sees case j's noise stream j, wherever it
            # sits in the batch (so a point's cost does not depend on the other points)
            per_run.setdefault("run_index", float(number))
            key = tuple(sorted(fixed.items()))
            if key not in groups:
                groups[key] = (self.config.with_overrides(fixed), [])
            groups[key][1].append(per_run)
        return list(groups.values())

    def check_population(self, points: int) -> None:
        """``ValueError`` where evaluating ``points`` points at once would exceed the
        engine's trace limit (:data:`smcsim.sim.engine.MAX_TRACE_BYTES`) in any engine call
        that keeps a trace (a compiled closed loop keeps none)."""
        for config, runs in self._groups:
            setup = sc.build(config, self.controller)
            spec = setup.spec
            if compiles_whole_loop(spec, setup.controller):
                continue
            try:
                check_trace_size(points * len(runs), spec.nt, spec.x0.shape[1])
            except ValueError as err:
                raise ValueError(
                    f"--particles {points} x {len(runs)} cases: {err}; use fewer particles"
                ) from None

    def feasible(self, values: np.ndarray) -> np.ndarray:
        """Rows whose every value lies in its scenario parameter's range."""
        ok = np.all(np.isfinite(values), axis=1)
        for j, name in enumerate(self.space.names):
            ok &= self._schema[name].admits(values[:, j])
        return ok

    def __call__(self, z: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
        """The risk over the cases of each point ``(n, d)`` of the optimiser's space;
        ``bound`` (n,): see :meth:`score`."""
        return self.score(self.space.values(np.asarray(z, dtype=np.float64)), bound=bound)

    def score(
        self,
        values: np.ndarray,
        cases: Sequence[Mapping[str, Any]] | None = None,
        bound: np.ndarray | None = None,
    ) -> np.ndarray:
        """The risk over ``cases`` (default: the problem's) of gain rows ``(n, d)``.

        ``bound`` (n,), cost ``ise`` only: a point whose cost is sure to exceed its bound
        stops early and costs a lower bound of its cost (above the bound). Only runs of the
        problem's own cases count in :attr:`evaluations`.
        """
        return self.case_costs(values, cases, bound)[0]

    def case_costs(
        self,
        values: np.ndarray,
        cases: Sequence[Mapping[str, Any]] | None = None,
        bound: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(risk (n,), per-case costs (n, cases))`` of gain rows ``(n, d)``; see
        :meth:`score`. The per-case costs of a point stopped at its bound are lower bounds
        (0 for a case it did not run); every cost of a point that cannot run is
        :data:`INFEASIBLE`."""
        own = cases is None
        groups = self._groups if own else self._group_cases(cases)
        values = np.atleast_2d(values)
        n = values.shape[0]
        count = sum(len(runs) for _, runs in groups)
        out = np.full(n, INFEASIBLE)
        costs = np.full((n, count), INFEASIBLE)
        ok = np.flatnonzero(self.feasible(values))
        if ok.size == 0:
            return out, costs
        costs[ok] = 0.0
        limit = np.full(n, np.inf)
        if bound is not None and self.cost == "ise":
            b = np.broadcast_to(np.asarray(bound, dtype=np.float64), (n,))
            limit = np.where(np.isfinite(b), b * (1.0 + CAP_MARGIN), np.inf)
        cut = np.zeros(n, dtype=bool)
        start = 0
        for config, runs in groups:
            m = len(runs)
            columns = np.arange(start, start + m)
            start += m
            # a point past its bound skips its other cases
            todo = ok[self.risk(costs[ok]) <= limit[ok]]
            if todo.size == 0:
                continue
            batch = {name: np.repeat(values[todo, j], m) for j, name in enumerate(self.space.names)}
            for key in {k for r in runs for k in r}:
                base = config[key]
                batch[key] = np.tile([r.get(key, base) for r in runs], todo.size)
            stop = None
            if np.isfinite(limit[todo]).any():
                w, dt = self.weights, float(config["control_period"])
                # the reaching, chatter and ptp terms count as 0 in the cap; a run that
                # diverges costs at least DIVERGED
                stop = CostCap(
                    limit[todo],
                    dt,
                    group=m,
                    tv=w.get("tv", 0.0),
                    effort=w.get("effort", 0.0),
                    aggregate=self.risk,
                    prior=np.delete(costs[todo], columns, axis=1),
                    ended=DIVERGED,
                )
            setup = sc.build(config, self.controller, n=todo.size * m, batch=batch)
            spec = setup.spec
            if self.threads and hasattr(spec.plant, "nthread"):
                spec = dataclasses.replace(
                    spec, plant=dataclasses.replace(spec.plant, nthread=self.threads)
                )
            swingup = self.cost == "swingup"
            result = simulate_sums(
                spec,
                setup.controller,
                stop=stop,
                late=float(config["transient"]),
                window=sc.final_window(config),
                final=float(config["success_window"]) if swingup else None,
            )
            if own:
                self.evaluations += todo.size * m
                self.periods_simulated += int(result.valid_samples.sum())
                self.periods_started += todo.size * m * spec.nt
            costs[np.ix_(todo, columns)] = self._run_costs(config, result).reshape(todo.size, m)
            stopped = np.array([st == Status.STOPPED for st in result.status])
            cut[todo] |= stopped.reshape(todo.size, m).any(axis=1)
        if own:
            self.stopped_points += int(np.count_nonzero(cut))
        out[ok] = self.risk(costs[ok])
        return out, costs

    def _run_costs(self, config: sc.ScenarioConfig, result: RunSums) -> np.ndarray:
        """Each run's cost from its sums: its swing-up time where it succeeds by the
        scenario's criteria, else ``2 duration`` plus its final angle error (cost
        ``swingup``), or the weighted sum of its terms (cost ``ise``); a run that did not
        end well costs :data:`DIVERGED` and more the sooner it ended."""
        valid = result.valid_samples
        done = np.array([s in (Status.OK, Status.STOPPED) for s in result.status])
        if self.cost == "swingup":
            success, time = swingup_outcome(
                result, force_limit=config["force_limit"], final_angle=config["success_tol"]
            )
            missed = 2 * config["duration"] + np.nan_to_num(result.final_max_abs_angle, nan=np.pi)
            cost = np.where(success, time, missed)
        else:
            w = self.weights
            cost = result.ise.copy()
            for term in ("tv", "effort", "chatter", "ptp", "cart", "reach"):
                if w.get(term):
                    # (a run stopped before the window has no peak to peak: 0 so far)
                    cost = cost + w[term] * np.nan_to_num(getattr(result, term))
        return np.where(done, cost, DIVERGED * (2.0 - valid / result.nt))


def validation_cases(config: sc.ScenarioConfig) -> list[dict[str, Any]]:
    """Held-out cases for a scenario: other initial states, disturbance amplitudes and
    true-plant parameter errors than the tuning case (the scenario as configured), as its
    plant family declares them (:attr:`smcsim.scenarios.Family.held_out`)."""
    sc.check_config(config)
    return list(config.scenario.family.held_out(config))
