"""The cost cap: the tuner's stop rule, which ends a point's runs once they cannot beat its
particle's best, and the quadratic cost it shares with the final score.

The engine sees it as any :class:`smcsim.sim.loops.SizedStopRule`; only the tuner knows what
it sums.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from smcsim._validate import check_range
from smcsim.sim.sums import row_sums

__all__ = ["CostCap", "quadratic_cost"]


def quadratic_cost(
    error: np.ndarray,
    applied: np.ndarray,
    dt: float,
    tv: float = 0.0,
    effort: float = 0.0,
    last: np.ndarray | None = None,
) -> np.ndarray:
    """Per run (rows of ``(n, k)`` samples): ``int e^2 dt + tv sum |du| + effort int u^2 dt``
    of the error and the applied control; ``last`` (n,), the applied control just before
    these samples, adds the first jump (a window of a longer run). NaN samples count as 0."""
    e = np.where(np.isnan(error), 0.0, error)
    cost = row_sums(e * e) * dt
    if tv or effort:
        u = np.where(np.isnan(applied), 0.0, applied)
        if tv:
            jumps = row_sums(np.abs(np.diff(u, axis=1)))
            if last is not None:
                jumps = jumps + np.abs(u[:, 0] - last)
            cost = cost + tv * jumps
        if effort:
            cost = cost + effort * row_sums(u**2) * dt
    return cost


class CostCap:
    """Stop each group of ``group`` consecutive runs once the :func:`quadratic_cost` its
    runs have run up passes its ``room`` (``(n // group,)``; ``inf``: never). A run that
    ends otherwise (diverged, off its track) counts ``ended`` from then on (default 0: it
    leaves its group's sum).

    ``aggregate`` (default: the sum) turns a group's per-run costs, after ``prior``
    ``(n // group, p)`` costs of the group's other runs (run in other engine calls; 0 for
    those not run yet), into the number compared with its room: any function monotone in
    every run's cost keeps the stop exact (:class:`smcsim.tuning.risk.Risk`).

    A :class:`smcsim.sim.loops.SizedStopRule` and :class:`smcsim.sim.loops.SumStopRule`:
    applied at each stop-rule window, where it is told which runs are still going; one
    instance serves one simulation.
    """

    def __init__(
        self,
        room: np.ndarray,
        dt: float,
        *,
        group: int = 1,
        tv: float = 0.0,
        effort: float = 0.0,
        aggregate: Callable[[np.ndarray], np.ndarray] | None = None,
        prior: np.ndarray | None = None,
        ended: float = 0.0,
    ) -> None:
        room = check_range(room, "cost cap room", allow_inf=True)
        self.room = np.atleast_1d(np.asarray(room, dtype=np.float64))
        if isinstance(group, bool) or not isinstance(group, int | np.integer) or group < 1:
            raise ValueError(f"cost cap group must be a whole number >= 1, got {group!r}")
        self.group = int(group)
        self.dt = float(check_range(dt, "cost cap dt", low=0.0, low_open=True))
        self.tv = float(check_range(tv, "cost cap tv", low=0.0))
        self.effort = float(check_range(effort, "cost cap effort", low=0.0))
        self.ended = float(check_range(ended, "cost cap ended", low=0.0))
        self.aggregate = aggregate or (lambda costs: costs.sum(axis=1))
        groups = self.room.size
        self.prior = np.zeros((groups, 0)) if prior is None else np.asarray(prior, dtype=float)
        if self.prior.ndim != 2 or self.prior.shape[0] != groups:
            raise ValueError(
                f"cost cap prior must have one row per group ({groups}), got {self.prior.shape}"
            )
        self.runs = groups * self.group
        self.sofar = np.zeros(self.runs)
        self.last: np.ndarray | None = None  # the previous window's last applied control

    def __call__(
        self, k0: int, k1: int, signals: Mapping[str, np.ndarray], alive: np.ndarray, /
    ) -> np.ndarray:
        """The runs to stop after the window ``signals`` (samples ``k0:k1``); ``alive``:
        the runs still going at its end (the others' samples mean nothing: not counted).

        Only the live runs' rows are summed (bounded, finite values: a run whose state or
        command ran away is no longer live)."""
        live = np.flatnonzero(alive)
        applied = signals["applied"][live]
        last = None if self.last is None else self.last[live]
        self.sofar[~alive] = self.ended
        self.sofar[live] += quadratic_cost(
            signals["error"][live], applied, self.dt, self.tv, self.effort, last
        )
        self.last = np.zeros(self.runs)
        self.last[live] = applied[:, -1]
        return self._over(alive)

    def on_sums(self, k1: int, sums: Mapping[str, np.ndarray], alive: np.ndarray, /) -> np.ndarray:
        """The runs to stop, told each run's sums over its samples before ``k1``
        (:class:`smcsim.sim.sums.RunSums`' terms) by runs that keep no trace: the same
        :func:`quadratic_cost`, from the sums."""
        self.sofar = sums["ise"] + self.tv * sums["tv"] + self.effort * sums["effort"]
        self.sofar[~alive] = self.ended
        return self._over(alive)

    def _over(self, alive: np.ndarray) -> np.ndarray:
        costs = np.concatenate([self.prior, self.sofar.reshape(-1, self.group)], axis=1)
        over = self.aggregate(costs) > self.room
        return np.repeat(over, self.group) & alive
