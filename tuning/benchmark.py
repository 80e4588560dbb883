"""The fair benchmark: every law tuned alike on one task, judged on the nominal plant and on
a held-out mismatch draw, with Pareto fronts of tracking error against control activity.

A :class:`Task` is a scenario with the overrides that make it the benchmark's (an
actuator limit for Van der Pol), its cost weights and its mismatch envelope. Every law
of :data:`LAWS` that applies is tuned with the same optimiser, budget, seeds, cost and
search-range rule (the default range of each of its gains,
:data:`smcsim.tuning.problem.DEFAULT_BOUNDS`, log-scaled where the table says so):

- ``defaults``: the scenario's gains, untuned (the paper's, or ours where it gives none);
- ``nominal``: tuned on the nominal plant, one run per seed;
- ``robust``: tuned over ``samples`` plants of the envelope (the mean cost), per seed.

A law's tuned gains on a task are all that it needs there: every sliding law that
switches with ``sat`` tunes its boundary layer ``phi`` as well (1-SMC and PID-SMC(eq) run
with ``sat``, their ``sign`` versions are the laws ``smc/sign`` and ``pid-smc-eq/sign``);
on a swing-up scenario a law that sees only ``theta`` tunes the lean loop that centres the
cart (``swing_lean_kx, swing_lean_kv, swing_lean_ki``), and the LQR its integral on the
cart (``lqr_q_x_int``). The cost's weights come from the task alone (:func:`task_weights`).

Each tuned gain set is run on the nominal plant (ISE, peak ``|u|``, steady control TV,
success) and on a held-out draw of ``holdout`` plants of the envelope, the draw of the
seed (:mod:`smcsim.tuning.robust`; a nominal and a robust gain set of one seed meet the
same plants). The effort weight's sweep (``sweep``, factors on the task's effort weight,
nominal tuning, the first seed) gives each law's points of nominal ISE against peak
``|u|`` and against steady TV, and their fronts: the points no other point of the law
beats on both. The ranking's sensitivity to the weights (``sensitivity``, factors on each
weight in turn, nominal tuning, the first seed) orders the laws by their tuned cost at
each setting (:func:`sensitivity_rows`).

The work is a list of units (law, mode, seed, scaled weight and factor), each a tuning run and its
evaluation; a checkpoint holds the finished units (written atomically after each), so a
killed benchmark resumes where it stopped and ends with the same results.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim._validate import check_range, check_size
from smcsim.control.controllers import SLIDING_CONTROLLERS, reaching_law_of
from smcsim.io import atomic_write_json
from smcsim.sim.metrics import FINAL_CART_M
from smcsim.study import run_study
from smcsim.study.envelopes import CARTPOLE_ENVELOPE
from smcsim.study.summary import wilson
from smcsim.tuning.parallel import Backend, Connection
from smcsim.tuning.problem import PENALTY, Space, TuningProblem, default_params
from smcsim.tuning.robust import Envelope, holdout_report, plant_cases
from smcsim.tuning.run import tune

__all__ = [
    "DEFAULT_LAWS",
    "LAWS",
    "MODES",
    "TANK_PROTOCOL",
    "TASKS",
    "TERM_SHARE",
    "Budget",
    "Law",
    "Task",
    "front",
    "run_benchmark",
    "task_weights",
]

MODES = ("defaults", "nominal", "robust")


@dataclass(frozen=True)
class Law:
    """A control law of the benchmark: a controller and the overrides that select it (a
    reaching law)."""

    label: str
    controller: str
    overrides: Mapping[str, str] = field(default_factory=dict)


LAWS: dict[str, Law] = {
    law.label: law
    for law in (
        Law("pid", "pid"),
        Law("smc", "smc", {"switching": "sat"}),
        Law("pid-smc-eq", "pid-smc-eq", {"switching": "sat"}),
        Law("pid-smc", "pid-smc"),
        Law("lqr", "lqr"),
        Law("pid-smc/super-twisting", "pid-smc", {"reaching_law": "super-twisting"}),
        Law("pid-smc/discrete", "pid-smc", {"reaching_law": "discrete"}),
        # the paper's own switching of its baselines, on request
        Law("smc/sign", "smc", {"switching": "sign"}),
        Law("pid-smc-eq/sign", "pid-smc-eq", {"switching": "sign"}),
    )
}
# the laws a benchmark runs unless told otherwise: every sliding law with sat (or the
# sign its reaching law is defined with)
DEFAULT_LAWS = tuple(name for name in LAWS if not name.endswith("/sign"))
# the lean loop (the swing-up wrapper's outer loop) a law that sees only theta needs
LEAN_LOOP = ("swing_lean_kx", "swing_lean_kv", "swing_lean_ki")
# each added cost term, at its scale, costs this share of a run held at its success band
TERM_SHARE = 0.1


def task_weights(
    config: sc.ScenarioConfig, control_scale: float, terms: Sequence[str]
) -> dict[str, float]:
    """The cost's weights of a task, from the task alone: ``TERM_SHARE * S / scale`` per
    term, where ``S = success_tol^2 * duration`` is the ISE of a run held at its success
    band and each term's scale is what the task sets for it, from the control scale ``U``
    (the peak of the control that holds the reference exactly on the task's plant):

    - ``effort`` (``int u^2 dt``): ``U^2 * duration``;
    - ``chatter`` (steady TV): ``U * (duration - transient) / 1 s``, a control that swings
      through its scale once a second;
    - ``cart`` (``int x^2 dt``): the swing-up's cart band squared times the duration.
    """
    check_range(control_scale, "control_scale", low=0.0, low_open=True)
    duration, tol = float(config["duration"]), float(config["success_tol"])
    scales = {
        "effort": control_scale**2 * duration,
        "chatter": control_scale * (duration - float(config["transient"])),
        "cart": FINAL_CART_M**2 * duration,
    }
    unknown = [t for t in terms if t not in scales]
    if unknown:
        raise ValueError(f"no scale for the cost term {unknown[0]!r}; terms: {', '.join(scales)}")
    ise = tol**2 * duration
    return {t: float(f"{TERM_SHARE * ise / scales[t]:.3g}") for t in terms}


@dataclass(frozen=True)
class Task:
    """A benchmark task: ``scenario`` with ``overrides``; ``control_scale``, the peak of the
    control that holds the reference exactly on the task's plant (``why`` says how it is
    got); the cost ``terms`` added to the ISE, weighted by :func:`task_weights` unless
    ``given_weights`` replace them; ``vary``, the mismatch envelope of the robust tuning
    and the held-out draw; ``why``, what makes it a task a rig could run (or that it is
    the paper's)."""

    scenario: str
    overrides: Mapping[str, Any]
    control_scale: float
    vary: tuple[str, ...]
    why: str
    terms: tuple[str, ...] = ("effort", "chatter")
    given_weights: Mapping[str, float] | None = None

    def config(self) -> sc.ScenarioConfig:
        return sc.load(self.scenario, self.overrides)

    @property
    def weights(self) -> dict[str, float]:
        if self.given_weights is not None:
            return dict(self.given_weights)
        return task_weights(self.config(), self.control_scale, self.terms)


# The tank task's protocol (ours): the scenario's events closer, the set point step at
# 200 s, the leak at 280 s, 360 s in all, each set point judged over its last 40 s and the
# steady TV from 40 s (at the inflow limit a set point is reached in about 40 s), and
# every law sampled at 0.025 s instead of the paper's 0.01 s (the paper's PID-SMC gains
# keep their ISE and steady TV there). The first set point is held 160 s once reached:
# with a shorter hold the cheapest tuning overshoots it, to meet the higher second set
# point sooner, and fails the first set point's band. 8.3 times fewer control periods a
# run than the scenario's 1200 s, so that the full protocol fits the hour;
# benchmarks/tank_protocol.py compares the verdicts of the two.
TANK_PROTOCOL: Mapping[str, Any] = {
    "duration": 360.0,
    "ref_times": "0,200",
    "leak_time": 280.0,
    "success_window": 40.0,
    "transient": 40.0,
    "control_period": 0.025,
    "physics_step": 0.025,
}

TASKS: dict[str, Task] = {
    "cartpole-balance-rig": Task(
        "cartpole-balance-rig",
        {},
        2.0,
        CARTPOLE_ENVELOPE,
        "10 N motor, +-1.5 m track, a matched 2 sin t N disturbance (F = -d rejects it "
        "within 2 N, the control scale); success on theta and the cart",
        ("effort", "chatter", "cart"),
    ),
    "cartpole-balance": Task(
        "cartpole-balance",
        {},
        5.2,
        ("true_cart_mass=*0.7:1.3", "true_pole_mass=*0.7:1.3", "true_pole_com=*0.85:1.15"),
        "the paper's task, for reproduction: no force or track limit; F = -d / g(0) holds "
        "the pole upright against d = 10 sin t in the theta'' channel and peaks at 5.2 N",
    ),
    "vdp-track": Task(
        "vdp-track",
        {"u_limit": 25.0},
        9.9,
        ("true_stiffness=*0.8:1.2", "true_damping=*0.8:1.2", "true_input_gain=*0.8:1.2"),
        "|u| <= 25 (ours): the ideal control y_d'' + a y_d - mu (1 - y_d^2) y_d' - d peaks at 9.90",
    ),
    "tank-leak": Task(
        "tank-leak",
        TANK_PROTOCOL,
        355.0,
        ("true_discharge=*0.8:1.2", "true_radius=*0.95:1.05"),
        "the paper's inflow limit [0, 400] L/h; holding 35 cm against the outflow and the "
        "leak takes (55 + 5) sqrt(35) = 355 L/h; the scenario's events closer (360 s) and "
        "sampled at 0.025 s (ours, every law alike: TANK_PROTOCOL)",
    ),
}


def _factors(option: str, factors: tuple[float, ...]) -> None:
    for f in factors:
        if not (isinstance(f, int | float) and math.isfinite(f) and f >= 0):
            raise ValueError(f"{option} factors must be finite numbers >= 0, got {f!r}")
    repeated = sorted({f for f in factors if factors.count(f) > 1})
    if repeated:
        raise ValueError(f"{option} gives the factor {repeated[0]:g} twice")


@dataclass(frozen=True)
class Budget:
    """The tuning budget every law gets: optimiser, population, iterations, seeds; the
    robust tuning's ``samples`` plants (0: no robust tuning); the held-out draw's size;
    the effort weight's ``sweep`` factors (besides 1); the ``sensitivity`` factors applied
    to each weight in turn (besides 1; the effort's shared with the sweep)."""

    optimizer: str = "mpso"
    particles: int = 50
    iters: int = 90
    seeds: int = 5
    samples: int = 8
    holdout: int = 200
    sweep: tuple[float, ...] = (0.0, 0.1, 10.0, 100.0)
    sensitivity: tuple[float, ...] = (0.1, 10.0)

    def __post_init__(self) -> None:
        check_size("particles", self.particles)
        check_size("iters", self.iters)
        check_size("seeds", self.seeds)
        check_size("holdout", self.holdout)
        check_size("robust_samples", self.samples)
        _factors("--sweep", self.sweep)
        _factors("--sensitivity", self.sensitivity)


# a unit: (law, mode, seed, the weight scaled ("" for none), its factor)
Unit = tuple[str, str, int, str, float]


def _unit_key(law: str, mode: str, seed: int, weight: str, factor: float) -> str:
    scaled = f"{weight}x{factor:g}" if weight else "1"
    return f"{law}|{mode}|{seed}|{scaled}"


def units(laws: Sequence[str], budget: Budget, weights: Sequence[str] = ("effort",)) -> list[Unit]:
    """The benchmark's work in order: per law its defaults, each seed's nominal and robust
    tuning, then on the first seed the effort sweep and the sensitivity of each of
    ``weights`` (a setting the sweep has already run is not run twice)."""
    out: list[Unit] = []
    for law in laws:
        out.append((law, "defaults", 0, "", 1.0))
        for seed in range(budget.seeds):
            out.append((law, "nominal", seed, "", 1.0))
            if budget.samples:
                out.append((law, "robust", seed, "", 1.0))
        scaled = [("effort", f) for f in budget.sweep if f != 1.0]
        scaled += [
            (w, f) for w in weights for f in budget.sensitivity if f != 1.0 and (w, f) not in scaled
        ]
        out.extend((law, "nominal", 0, w, f) for w, f in scaled)
    return out


def applicable(task: Task, laws: Sequence[str] | None = None) -> list[str]:
    """The laws of ``laws`` (default: all) that run on ``task``; ``ValueError`` naming an
    unknown one."""
    names = list(DEFAULT_LAWS) if laws is None else list(laws)
    if not names:
        raise ValueError(f"--laws names no law; laws: {', '.join(LAWS)}")
    unknown = [n for n in names if n not in LAWS]
    if unknown:
        raise ValueError(f"unknown law {unknown[0]!r}; laws: {', '.join(LAWS)}")
    repeated = [n for k, n in enumerate(names) if n in names[:k]]
    if repeated:
        raise ValueError(f"--laws names {repeated[0]} twice")
    controllers = task.config().scenario.controllers
    return [n for n in names if LAWS[n].controller in controllers]


def _setup(task: Task, law: Law) -> tuple[sc.ScenarioConfig, str, tuple[str, ...]]:
    """The configuration, the controller run and the gains tuned of ``law`` on ``task``: on
    a swing-up scenario the law is the swing-up controller's balance law, a law that sees
    only ``theta`` tunes the lean loop and the LQR its integral on the cart; a law that
    switches with ``sat`` tunes ``phi``."""
    config = task.config()
    if config.scenario.default_controller == "swingup":
        config = config.with_overrides({"balance_law": law.controller, **law.overrides})
        controller = "swingup"
    else:
        config = config.with_overrides(dict(law.overrides))
        controller = law.controller
    params = default_params(law.controller, config)
    sliding = law.controller in SLIDING_CONTROLLERS
    if sliding and reaching_law_of(law.controller, config.values)[1] == "sat":
        params = (*params, "phi")
    if controller == "swingup":  # the rig: the cart's centring is part of the law
        params = (*params, "lqr_q_x_int") if law.controller == "lqr" else (*params, *LEAN_LOOP)
    return config, controller, params


def _nominal(config: sc.ScenarioConfig, controller: str, gains: Mapping[str, float]) -> dict:
    run = config.with_overrides(dict(gains))
    result = sc.run(run, controller)
    m = sc.scenario_metrics(run, result)
    out = {
        "status": result.status[0].value,
        "success": bool(m["success"]),
        "ise": m["ise"],
        "max_abs_u": m["max_abs_u"],
        "control_tv_steady": m["control_tv_steady"],
    }
    if config.scenario.plant == "cartpole":
        out["max_abs_cart_position_m"] = m["max_abs_cart_position_m"]
    return out


def _holdout_entry(entry: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "successes": int(entry["successes"]),
        "samples": int(entry["samples"]),
        "success_rate": float(entry["success_rate"]),
        "success_rate_95ci": [float(x) for x in entry["success_rate_95ci"]],
    }


def run_unit(
    task: Task,
    law_name: str,
    mode: str,
    seed: int,
    weight: str,
    factor: float,
    budget: Budget,
    connection: Connection,
    plant: str = "mujoco",
) -> dict[str, Any]:
    """One unit: tune (unless ``defaults``) on the workers of ``connection`` with the
    task's ``weight`` scaled by ``factor`` (``""``: none), on the cart-pole's ``plant``
    (``twin``: its analytic twin), then judge on the task's nominal plant and, at the
    task's own weights, on the seed's held-out draw, both on MuJoCo (and, tuned on the
    twin, the held-out draw on the twin too: ``holdout_tuned_plant``)."""
    backend = connection.backend
    law = LAWS[law_name]
    config, controller, params = _setup(task, law)
    tuned_on = config if plant == "mujoco" else config.with_overrides({"plant": plant})
    weights = dict(task.weights)
    if weight:
        weights[weight] = weights.get(weight, 0.0) * factor
    env = Envelope(task.vary, budget.samples or None, holdout=budget.holdout)
    t0 = time.perf_counter()
    report: dict[str, Any] = {}
    if mode == "defaults":
        problem = TuningProblem(tuned_on, controller, Space.make(params), weights=weights)
        gains = {n: float(config[n]) for n in params}
        cost = float(problem.score(np.array([[gains[n] for n in params]]))[0])
    else:
        report, _, problem = tune(
            tuned_on,
            controller,
            params=params,
            method=budget.optimizer,
            particles=budget.particles,
            iters=budget.iters,
            seed=seed,
            weights=weights,
            envelope=env if mode == "robust" else None,
            connection=connection,
            validation=[],
            judge_defaults=False,  # the defaults unit judges those
            summary=False,  # the unit reads the best gains and cost alone
        )
        gains, cost = report["best_gains"], report["best_cost"]
    out: dict[str, Any] = {
        "law": law_name,
        "mode": mode,
        "seed": seed,
        "scale": {"weight": weight, "factor": factor} if weight else None,
        "gains": gains,
        "cost": cost if cost < PENALTY else None,
        "nominal": _nominal(config, controller, gains),
        "holdout": None,
    }
    if not weight:

        def judged(on: TuningProblem) -> dict[str, Any]:
            runner = lambda study: run_study(study, threads=backend.threads)  # noqa: E731
            # success alone: the draw's cost is not read (one simulation of it, not two)
            report = holdout_report(on, controller, env, seed, {"tuned": gains}, runner, cost=False)
            return report[0]["tuned"]

        # tuned on this plant: its own held-out verdict (the robust run made it already)
        own = report["holdout"]["gains"]["tuned"] if mode == "robust" else None
        if plant == "mujoco":
            out["holdout"] = _holdout_entry(own or judged(problem))
        else:
            engine = TuningProblem(config, controller, Space.make(params), weights=weights)
            out["holdout"] = _holdout_entry(judged(engine))
            out["holdout_tuned_plant"] = _holdout_entry(own or judged(problem))
    out["wall_s"] = time.perf_counter() - t0
    return out


def front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats on both coordinates (lower is better;
    a point equal to another on both is kept once), in order of the first coordinate."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    kept: list[int] = []
    best = math.inf
    for i in order:
        if points[i][1] < best:
            kept.append(i)
            best = points[i][1]
    return kept


def _fmt(x: float | None, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}g}"


def _mean_sd(values: Sequence[float | None]) -> str:
    done = [v for v in values if v is not None]
    if not done:
        return "failed"
    failed = len(values) - len(done)
    text = _fmt(float(np.mean(done)))
    if len(done) > 1:
        text += f" ± {_fmt(float(np.std(done, ddof=1)), 2)}"
    return text + (f" ({failed} failed)" if failed else "")


def _median(values: Sequence[float | None]) -> float | None:
    done = [v for v in values if v is not None]
    return float(np.median(done)) if done else None


def _judged(results: Sequence[Mapping[str, Any]], laws: Sequence[str]):
    """Per law and mode with held-out runs: its units, the medians over seeds of their
    nominal ISE, peak |u| and steady TV (as text), and the held-out successes and samples
    pooled over the seeds' draws."""
    for law in laws:
        for mode in MODES:
            mine = [r for r in results if r["law"] == law and r["mode"] == mode and r["holdout"]]
            if not mine:
                continue
            nom = [r["nominal"] for r in mine]
            yield (
                law,
                mode,
                mine,
                {
                    "ise": _fmt(_median([m["ise"] for m in nom])),
                    "peak_u": _fmt(_median([m["max_abs_u"] for m in nom]), 3),
                    "tv": _fmt(_median([m["control_tv_steady"] for m in nom]), 3),
                    "wins": sum(r["holdout"]["successes"] for r in mine),
                    "n": sum(r["holdout"]["samples"] for r in mine),
                    "twin": [
                        r["holdout_tuned_plant"] for r in mine if r.get("holdout_tuned_plant")
                    ],
                },
            )


def summary_rows(results: Sequence[Mapping[str, Any]], laws: Sequence[str]) -> list[list[str]]:
    """The table: per law and mode, the tuned cost over seeds (mean ± sd), the medians over
    seeds of the nominal ISE, peak |u| and steady TV, the nominal successes, the held-out
    success pooled over the seeds' draws with its Wilson interval, and the wall time."""
    rows = []
    for law, mode, mine, st in _judged(results, laws):
        lo, hi = wilson(st["wins"], st["n"])
        rows.append(
            [
                f"`{law}`",
                mode,
                _mean_sd([r["cost"] for r in mine]),
                st["ise"],
                st["peak_u"],
                st["tv"],
                f"{sum(r['nominal']['success'] for r in mine)} of {len(mine)}",
                f"{100 * st['wins'] / st['n']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]",
                f"{sum(r['wall_s'] for r in mine):.0f}",
            ]
        )
        if st["twin"]:  # tuned on the twin: the same draw judged there
            wins, n = (sum(e[k] for e in st["twin"]) for k in ("successes", "samples"))
            lo, hi = wilson(wins, n)
            rows[-1].append(f"{100 * wins / n:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]")
    return rows


def summary_values(results: Sequence[Mapping[str, Any]], laws: Sequence[str]) -> dict[str, str]:
    """The table's figures that the docs quote, as text: ``LAW.MODE.held_out`` (pooled
    held-out success, %), ``.ise`` (median nominal ISE), ``.peak_u`` (median peak
    ``|u|``) and ``.tv`` (median steady TV); a law's ``/`` is written ``-``."""
    out = {}
    for law, mode, _, st in _judged(results, laws):
        key = f"{law.replace('/', '-')}.{mode}"
        out[f"{key}.held_out"] = f"{100 * st['wins'] / st['n']:.1f} %"
        if st["twin"]:
            wins, n = (sum(e[k] for e in st["twin"]) for k in ("successes", "samples"))
            out[f"{key}.held_out_twin"] = f"{100 * wins / n:.1f} %"
        for name in ("ise", "peak_u", "tv"):
            out[f"{key}.{name}"] = st[name]
    return out


TWIN_COLUMN = "held-out success on the twin %, [95 % CI]"
COLUMNS = [
    "law",
    "gains",
    "cost, mean ± sd over seeds",
    "nominal ISE (median)",
    "peak abs u (median)",
    "steady TV (median)",
    "nominal success",
    "held-out success %, [95 % CI]",
    "wall (s)",
]


def _first_seed(
    results: Sequence[Mapping[str, Any]], law: str, weight: str
) -> dict[float, Mapping[str, Any]]:
    """The first seed's nominal units of ``law`` by their factor on ``weight`` (the unit
    at the task's own weights under 1)."""
    out = {}
    for r in results:
        if r["law"] != law or r["mode"] != "nominal" or r["seed"] != 0:
            continue
        if r["scale"] is None:
            out[1.0] = r
        elif r["scale"]["weight"] == weight:
            out[r["scale"]["factor"]] = r
    return out


def pareto(results: Sequence[Mapping[str, Any]], laws: Sequence[str]) -> dict[str, Any]:
    """Per law, the sweep's points (effort factor, nominal ISE, peak |u|, steady TV) of the
    runs that stayed up, and the indices of its two fronts."""
    out = {}
    for law in laws:
        pts = sorted(
            (
                (factor, r)
                for factor, r in _first_seed(results, law, "effort").items()
                if r["nominal"]["status"] == "ok" and r["nominal"]["ise"] is not None
            ),
            key=lambda fr: fr[0],
        )
        points = [
            {
                "effort_factor": factor,
                "ise": r["nominal"]["ise"],
                "max_abs_u": r["nominal"]["max_abs_u"],
                "control_tv_steady": r["nominal"]["control_tv_steady"] or 0.0,
            }
            for factor, r in pts
        ]
        out[law] = {
            "points": points,
            "front_peak_u": front([(p["ise"], p["max_abs_u"]) for p in points]),
            "front_steady_tv": front([(p["ise"], p["control_tv_steady"]) for p in points]),
        }
    return out


def _ranking(units: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Laws by tuned cost, best first (a law whose tuning found no completed run last)."""
    return sorted(units, key=lambda law: (units[law]["cost"] is None, units[law]["cost"] or 0.0))


def sensitivity(
    results: Sequence[Mapping[str, Any]],
    laws: Sequence[str],
    weights: Sequence[str],
    factors: Sequence[float],
) -> tuple[list[list[str]], dict[str, str]]:
    """The ranking's sensitivity to the weights: per setting (the task's weights, then
    each weight times each factor), the laws by their tuned cost at that setting (the
    first seed's nominal tuning), best first; and the values the docs quote:
    ``sensitivity.SETTING.best``, ``.order``, ``.cost.LAW`` (6 digits), and
    ``sensitivity.same_best`` (settings whose best law is the best at the task's
    weights)."""
    settings = [("", 1.0)] + [(w, f) for w in weights for f in factors if f != 1.0]
    rows, values = [], {}
    base_best = None
    same = total = 0
    for w, f in settings:
        at = {}
        for law in laws:
            unit = _first_seed(results, law, w or "effort").get(f if w else 1.0)
            if unit is not None:
                at[law] = unit
        if len(at) < len(laws):
            continue
        order = _ranking(at)
        label = f"{w} x {f:g}" if w else "the task's weights"
        key = f"{w}x{f:g}" if w else "base"
        rows.append([label, " < ".join(f"`{law}`" for law in order), f"`{order[0]}`"])
        values[f"sensitivity.{key}.best"] = order[0]
        values[f"sensitivity.{key}.order"] = " < ".join(order)
        for law in order:
            cost = at[law]["cost"]
            values[f"sensitivity.{key}.cost.{law.replace('/', '-')}"] = _fmt(cost, 6)
        if w:
            total += 1
            same += order[0] == base_best
        else:
            base_best = order[0]
    if total:
        values["sensitivity.same_best"] = f"{same} of {total}"
    return rows, values


SENSITIVITY_COLUMNS = ["weights", "laws by tuned cost, best first", "best"]


def plot_pareto(path: str | Path, name: str, fronts: Mapping[str, Any], units: str) -> None:
    """The two fronts of every law as one PNG (matplotlib, written atomically)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from smcsim.io import atomic_write_bytes

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for law, entry in fronts.items():
        pts = entry["points"]
        for ax, key, idx in (
            (axes[0], "max_abs_u", entry["front_peak_u"]),
            (axes[1], "control_tv_steady", entry["front_steady_tv"]),
        ):
            if not pts:
                continue
            (line,) = ax.plot(
                [pts[i][key] for i in idx], [pts[i]["ise"] for i in idx], "-o", label=law
            )
            ax.plot([p[key] for p in pts], [p["ise"] for p in pts], "x", color=line.get_color())
    unit = f" ({units})" if units else ""  # Van der Pol's control has no unit
    axes[0].set_xlabel(f"peak |u|{unit}")
    axes[1].set_xlabel(f"steady control TV{unit}")
    for ax in axes:
        ax.set_ylabel("nominal ISE")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.suptitle(f"{name}: fronts of the effort-weight sweep (x: dominated points)")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue(), "--png")


def run_benchmark(
    name: str,
    *,
    laws: Sequence[str] | None = None,
    budget: Budget | None = None,
    weights: Mapping[str, float] | None = None,
    backend: Backend | None = None,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    on_unit: Callable[[int, int, dict[str, Any]], None] | None = None,
    on_start: Callable[[dict[str, Any]], None] | None = None,
    plant: str | None = None,
) -> dict[str, Any]:
    """The benchmark of task ``name`` (:data:`TASKS`) as a JSON-ready report: the settings,
    every unit's result, the table (``tables.summary``) and the Pareto fronts.

    ``weights`` replace the task's cost weights; ``plant``: what the cart-pole tasks tune
    on (``twin``, the default: the analytic twin, every judgement still on MuJoCo and the
    held-out draw judged on the twin as well; ``mujoco``); ``checkpoint``: where finished
    units are
    kept, ``resume``: start from them (``ValueError`` if they belong to other settings).
    Every check that can be made before the first unit is made before it (the laws, each
    law's gains and cost, each tuning population's trace, the checkpoint, the backend's
    workers); then ``on_start(settings)`` is called, and ``on_unit(number, total, unit)``
    as each unit finishes. One set of workers (``backend``) serves every unit.
    """
    if name not in TASKS:
        raise ValueError(f"unknown benchmark task {name!r}; tasks: {', '.join(TASKS)}")
    task = TASKS[name]
    if weights is not None:
        task = dataclasses.replace(task, given_weights=dict(weights))
    budget = budget or Budget()
    backend = backend or Backend()
    cartpole = "plant" in task.config().values
    if plant is None:  # tune the cart-pole on its twin, judge on MuJoCo
        plant = "twin" if cartpole else "mujoco"
    if plant not in ("mujoco", "twin"):
        raise ValueError(f"--plant must be mujoco or twin, got {plant!r}")
    if plant != "mujoco" and not cartpole:
        raise ValueError(f"--plant {plant} applies to the cart-pole tasks; {name} is analytic")
    names = applicable(task, laws)
    if not names:
        raise ValueError(f"none of the laws given runs on {name}")
    env = Envelope(task.vary, budget.samples or None, holdout=budget.holdout)
    for law in names:  # every law's scenario, gains, cost and population, before any run
        config, controller, params = _setup(task, LAWS[law])
        if plant != "mujoco":
            config = config.with_overrides({"plant": plant})
        if not params:
            raise ValueError(f"{law} has no gain to tune on {name}")
        space = Space.make(params)
        TuningProblem(config, controller, space, weights=dict(task.weights)).check_population(
            budget.particles
        )
        if budget.samples:
            plants, cases = plant_cases(config, controller, env, 0)
            TuningProblem(
                plants, controller, space, cases, weights=dict(task.weights)
            ).check_population(budget.particles)
    meta = {
        "task": name,
        "scenario": task.scenario,
        "overrides": dict(task.overrides),
        "weights": dict(task.weights),
        "vary": list(task.vary),
        "laws": names,
        "plant": plant,
        "budget": {
            "optimizer": budget.optimizer,
            "particles": budget.particles,
            "iters": budget.iters,
            "seeds": budget.seeds,
            "samples": budget.samples,
            "holdout": budget.holdout,
            "sweep": list(budget.sweep),
            "sensitivity": list(budget.sensitivity),
        },
    }
    done: dict[str, dict[str, Any]] = {}
    if checkpoint is not None and resume and Path(checkpoint).exists():
        try:
            saved = json.loads(Path(checkpoint).read_text())
        except (OSError, ValueError) as err:
            raise ValueError(
                f"--checkpoint {checkpoint}: not a benchmark checkpoint ({err})"
            ) from None
        if saved.get("meta") != meta:
            raise ValueError(
                f"--resume: {checkpoint} holds a benchmark with other settings; "
                "give the same task, laws, budget and weights, or another --checkpoint"
            )
        done = dict(saved["units"])
    weight_names = list(task.weights)
    work = units(names, budget, weight_names)
    t0 = time.perf_counter()
    results = []
    # one set of workers for every unit; an unreachable scheduler fails here, before any
    with Connection(backend) as connection:
        if on_start is not None:
            on_start(meta)
        for number, (law, mode, seed, weight, factor) in enumerate(work):
            key = _unit_key(law, mode, seed, weight, factor)
            if key not in done:
                done[key] = run_unit(
                    task, law, mode, seed, weight, factor, budget, connection, plant
                )
                if checkpoint is not None:
                    atomic_write_json(checkpoint, {"meta": meta, "units": done}, "--checkpoint")
            results.append(done[key])
            if on_unit is not None:
                on_unit(number + 1, len(work), done[key])
    config, controller, _ = _setup(task, LAWS[names[0]])
    ranked, ranking_values = sensitivity(results, names, weight_names, budget.sensitivity)
    return {
        **meta,
        "why": task.why,
        "control_scale": task.control_scale,
        "results": results,
        "pareto": pareto(results, names),
        "tables": {
            "summary": {
                "columns": COLUMNS + ([TWIN_COLUMN] if plant != "mujoco" else []),
                "rows": summary_rows(results, names),
            },
            "sensitivity": {"columns": SENSITIVITY_COLUMNS, "rows": ranked},
        },
        "values": {
            **summary_values(results, names),
            **ranking_values,
            **{f"weight.{k}": f"{v:g}" for k, v in task.weights.items()},
            "units_wall": f"{sum(r['wall_s'] for r in results):.0f} s",
        },
        "control_units": sc.build(config, controller).spec.control_units,
        "backend": backend.describe(),
        "wall_time_s": time.perf_counter() - t0,
        "units_total_wall_s": sum(r["wall_s"] for r in results),
    }
