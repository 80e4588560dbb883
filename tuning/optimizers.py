"""Population optimisers behind one interface: ``minimize(cost, bounds, method=...)``.

``cost`` takes a whole population ``(n, d) -> (n,)`` (one batched engine call per
iteration). Every method draws only from the ``numpy.random.Generator`` made from
``seed`` (the same seed gives the same result; no global random state is left changed),
works on the box ``bounds`` (``(d, 2)``: low, high) and stops at ``budget`` evaluations.

- ``pso``: standard PSO (eqs. 12-13) with ``r1, r2``; constriction-type defaults
  ``w = 0.7298``, ``c1 = c2 = 1.49618``, velocity clamped to ``vmax`` times the box width.
- ``mpso``: the paper's modified PSO (eqs. 14-16, iteration index): the inertia and
  acceleration schedules of :mod:`smcsim.tuning.schedules`, ``subpops`` subpopulations
  that each follow their own best (the social term) and are reshuffled every
  ``regroup`` iterations, with ``r1, r2``, velocity clamping and box clipping. The paper
  names "5 subpopulations" without saying how they are formed or mixed: their
  round-robin membership, their own bests as the social term and the reshuffle every 10
  iterations are our reading, as are the random factors, the clamping and the box,
  which keep the swarm bounded where eq. 14's schedule diverges (``docs/paper.md``).
- ``mpso-literal``: eq. 14 exactly as printed: the same schedules, the swarm's global
  best ``G`` as the social term (subpopulations only where ``subpops`` is given), no
  random factors, no velocity clamping, no box (positions leave it freely; the cost
  decides what they are worth). It exists to show what the printed schedule does.

A run of ``iters`` iterations evaluates the initial population and then makes
``iters - 1`` velocity updates, at schedule indices ``0 .. iters - 2``.
- ``de``: :func:`scipy.optimize.differential_evolution` on the same batched cost
  (``vectorized=True``), population and iterations chosen to spend the same budget.
- ``cmaes``: CMA-ES of the ``cma`` package, whole population per ask/tell.

With ``cap=True`` the swarms call ``cost(x, bound)``, ``bound`` being each particle's
best cost so far (``inf`` at first): a swarm only asks whether a point beats its particle's
best, so a cost may stop evaluating a point once it is sure to exceed that bound and return
any value above it (:class:`smcsim.tuning.problem.TuningProblem` does); the search is then
exactly the one on full costs, while the history's mean and spread become lower bounds.

An :class:`OptimizeResult` carries the best point and cost, a per-iteration history
(best so far, population mean and spread) and, for the swarms, each iteration's
positions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smcsim._validate import check_callable, check_kind, check_range, check_whole
from smcsim.tuning.schedules import c1_schedule, c2_schedule, inertia_schedule

__all__ = ["METHODS", "SWARMS", "OptimizeResult", "minimize"]

METHODS = ("mpso", "mpso-literal", "pso", "de", "cmaes")
SWARMS = ("mpso", "mpso-literal", "pso")
Cost = Callable[[np.ndarray], np.ndarray]


@dataclass
class OptimizeResult:
    """What an optimiser found: ``x`` (d,), ``fun``, the history and the evaluations."""

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    status: str  # "budget" (evaluations spent) or "converged"
    history: list[dict[str, float]] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)  # per iteration, (n, d)
    method: str = ""


class _Tracker:
    """Wraps the cost: counts evaluations, keeps the best point, records each iteration."""

    def __init__(self, cost: Cost, budget: int, d: int, keep_positions: bool) -> None:
        self.cost, self.budget, self.d = cost, budget, d
        self.nfev = 0
        self.best_x = np.full(d, np.nan)
        self.best_f = np.inf
        self.history: list[dict[str, float]] = []
        self.positions: list[np.ndarray] = []
        self.keep_positions = keep_positions

    @property
    def left(self) -> int:
        return self.budget - self.nfev

    def __call__(self, x: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
        x = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
        f = self.cost(x) if bound is None else self.cost(x, bound.copy())
        f = np.asarray(f, dtype=np.float64).reshape(-1)
        if f.shape != (x.shape[0],):
            raise ValueError(f"cost must return one value per row, got shape {f.shape}")
        f = np.where(np.isfinite(f), f, np.finfo(np.float64).max)
        self.nfev += x.shape[0]
        with np.errstate(over="ignore", invalid="ignore"):
            mean, spread = float(np.mean(f)), float(np.std(f))
            position_spread = float(np.mean(np.std(x, axis=0)))
        j = int(np.argmin(f))
        if f[j] < self.best_f:
            self.best_f, self.best_x = float(f[j]), x[j].copy()
        self.history.append(
            {
                "iteration": len(self.history),
                "evaluations": self.nfev,
                "best": self.best_f,
                "mean": mean,
                "spread": spread,
                "position_spread": position_spread,
            }
        )
        if self.keep_positions:
            self.positions.append(x.copy())
        return f

    def result(self, method: str, status: str = "budget") -> OptimizeResult:
        return OptimizeResult(
            x=self.best_x,
            fun=self.best_f,
            nfev=self.nfev,
            nit=len(self.history),
            status=status,
            history=self.history,
            positions=self.positions,
            method=method,
        )


def _as_bounds(bounds: Any) -> np.ndarray:
    b = np.asarray(bounds, dtype=np.float64)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ValueError(f"bounds must have shape (d, 2), got {b.shape}")
    if not np.all(np.isfinite(b)) or not np.all(b[:, 0] < b[:, 1]):
        raise ValueError(f"each bound must be finite with low < high, got {b.tolist()}")
    return b


def _swarm(
    track: _Tracker,
    bounds: np.ndarray,
    rng: np.random.Generator,
    *,
    particles: int,
    literal: bool,
    schedule: bool,
    subpops: int,
    regroup: int,
    w: float,
    c1: float,
    c2: float,
    vmax: float | None,
    k_max: int,
    box: bool,
    cap: bool,
) -> None:
    lo, hi = bounds[:, 0], bounds[:, 1]
    width = hi - lo
    d = lo.size
    x = lo + rng.random((particles, d)) * width
    v = (rng.random((particles, d)) - 0.5) * width * 0.1
    f = track(x)
    pbest, pbest_f = x.copy(), f.copy()
    groups = np.arange(particles) % max(1, subpops)
    it = 0
    while track.left >= particles:
        if schedule:
            wi, c1i, c2i = inertia_schedule(it, k_max), c1_schedule(it), c2_schedule(it)
        else:
            wi, c1i, c2i = w, c1, c2
        if subpops > 1 and regroup > 0 and it > 0 and it % regroup == 0:
            groups = rng.permutation(groups)
        social = np.empty_like(x)
        for g in np.unique(groups):
            members = groups == g
            social[members] = pbest[members][np.argmin(pbest_f[members])]
        if literal:
            r1 = r2 = 1.0
        else:
            r1, r2 = rng.random((particles, d)), rng.random((particles, d))
        v = wi * v + c1i * r1 * (pbest - x) + c2i * r2 * (social - x)
        if vmax is not None:
            limit = vmax * width
            v = np.clip(v, -limit, limit)
        x = x + v
        if box:
            out = (x < lo) | (x > hi)
            x = np.clip(x, lo, hi)
            v = np.where(out, 0.0, v)  # a particle stopped by a wall loses that velocity
        f = track(x, pbest_f if cap else None)
        better = f < pbest_f
        pbest[better], pbest_f[better] = x[better], f[better]
        it += 1


def _de(track: _Tracker, bounds: np.ndarray, rng: np.random.Generator, particles: int) -> str:
    from scipy.optimize import differential_evolution

    d = bounds.shape[0]
    per = max(1, round(particles / d))  # scipy's population is popsize * d
    pop = per * d
    iters = max(0, track.budget // pop - 1)

    def batched(xt: np.ndarray) -> np.ndarray:  # scipy passes (d, S)
        return track(np.asarray(xt).T)

    res = differential_evolution(
        batched,
        bounds,
        popsize=per,
        maxiter=iters,
        seed=rng,
        vectorized=True,
        updating="deferred",
        polish=False,
        tol=0.0,
        atol=0.0,
        init="latinhypercube",
    )
    return "converged" if res.success and res.nit < iters else "budget"


def _cmaes(track: _Tracker, bounds: np.ndarray, seed_int: int, particles: int, sigma: float):
    import cma

    lo, hi = bounds[:, 0], bounds[:, 1]
    outer = np.random.get_state()  # noqa: NPY002  (cma draws from the global generator)
    try:
        np.random.seed(seed_int)  # noqa: NPY002
        es = cma.CMAEvolutionStrategy(
            list(0.5 * (lo + hi)),
            sigma * float(np.mean(hi - lo)),
            {
                "bounds": [list(lo), list(hi)],
                "popsize": particles,
                "seed": seed_int,
                "verbose": -9,
                "maxfevals": track.budget,
                "tolfun": 0,
                "tolx": 0,
                "tolfunhist": 0,
                "tolstagnation": 10**9,
            },
        )
        while track.left >= particles and not es.stop():
            xs = np.asarray(es.ask())
            es.tell(list(xs), list(track(xs)))
        return "budget" if track.left < particles else "converged"
    finally:
        np.random.set_state(outer)  # noqa: NPY002


def minimize(
    cost: Cost,
    bounds: Any,
    *,
    method: str = "mpso",
    budget: int | None = None,
    particles: int = 50,
    iters: int = 90,
    seed: int | np.random.Generator | None = 0,
    subpops: int | None = None,
    regroup: int = 10,
    w: float = 0.7298,
    c1: float = 1.49618,
    c2: float = 1.49618,
    vmax: float | None = 0.2,
    box: str = "clip",
    sigma: float = 0.3,
    keep_positions: bool = True,
    cap: bool = False,
) -> OptimizeResult:
    """Minimise ``cost`` over the box ``bounds`` with ``method`` (one of :data:`METHODS`).

    ``budget`` is the number of evaluations (default ``particles * iters``, the paper's
    50 x 90; the initial population is the first iteration). ``seed`` is an int or a
    ``Generator``. Swarm options: ``w``, ``c1``, ``c2`` (standard PSO's inertia and
    accelerations), ``subpops`` (MPSO; default 5, at most ``particles``; 1 for
    ``mpso-literal``) and
    ``regroup``, ``vmax`` (velocity clamp as a fraction of the box width, ``None`` for
    none), ``box`` (``clip``: a particle leaving
    the box is put back on its wall and loses that velocity component; ``none``). CMA-ES:
    ``sigma``, its initial step as a fraction of the box width. ``cap`` (swarms only):
    pass each particle's best cost to the cost as its bound (see the module's notes).
    """
    check_callable(cost, "cost")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    for name, value in (("w", w), ("c1", c1), ("c2", c2)):
        check_kind(value, name, int | float | np.floating, "a number")
        check_range(value, name)
    check_kind(sigma, "sigma", int | float | np.floating, "a number (a fraction of the box)")
    check_range(sigma, "sigma", low=0.0, low_open=True)
    check_whole(regroup, "regroup", 0)  # 0: the subpopulations never regroup
    check_kind(keep_positions, "keep_positions", bool, "True or False")
    check_kind(cap, "cap", bool, "True or False")
    if not (seed is None or isinstance(seed, np.random.Generator)):
        check_whole(seed, "seed", 0)
    if box not in ("clip", "none"):
        raise ValueError(f"box must be clip or none, got {box!r}")
    if vmax is not None and not vmax > 0:
        raise ValueError(f"vmax must be > 0 (a fraction of the box width) or None, got {vmax}")
    if cap and method not in SWARMS:
        raise ValueError(f"cap needs a swarm method ({', '.join(SWARMS)}), got {method!r}")
    b = _as_bounds(bounds)
    for name, value, low in (("particles", particles, 2), ("iters", iters, 1)):
        if not isinstance(value, int | np.integer) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    budget = particles * iters if budget is None else budget
    if not isinstance(budget, int | np.integer) or budget < particles:
        raise ValueError(f"budget must be an integer >= particles ({particles}), got {budget!r}")
    if subpops is None:  # eq. 14 has one swarm and its best G; MPSO's 5 are our reading
        subpops = 1 if method == "mpso-literal" else min(5, particles)
    if not isinstance(subpops, int | np.integer) or not 1 <= subpops <= particles:
        raise ValueError(f"subpops must be an integer in [1, particles], got {subpops!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    track = _Tracker(cost, int(budget), b.shape[0], keep_positions and method not in ("de",))
    status = "budget"
    if method in SWARMS:
        _swarm(
            track,
            b,
            rng,
            particles=particles,
            literal=method == "mpso-literal",
            schedule=method != "pso",
            subpops=subpops if method != "pso" else 1,
            regroup=regroup,
            w=w,
            c1=c1,
            c2=c2,
            vmax=None if method == "mpso-literal" else vmax,
            k_max=iters,
            box=box == "clip" and method != "mpso-literal",
            cap=cap,
        )
    elif method == "de":
        status = _de(track, b, rng, particles)
    else:
        status = _cmaes(track, b, int(rng.integers(1, 2**31 - 1)), particles, sigma)
    return track.result(method, status)
