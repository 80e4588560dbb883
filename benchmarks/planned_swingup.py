"""The planned swing-up (``swingup_mode=plan``) beside the energy pump (``energy``): on our
model through ``smcsim run cartpole-swingup`` (MuJoCo) and on each foreign model of
``smcsim.models.foreign`` through ``make_policy``, from hanging at rest and from perturbed
hanging starts (``hanging_state``, seeds 0 ..).

Per model and mode (the balance after capture the scenario's PID-SMC, or the LQR kept,
``balance_law=lqr``, designed on the same model: with the capture's weights or a cart
weight of 30, ``lqr_q_x=30``, both ``balance_design=weights``, or with the weights of
Bryson's rule on the model, ``balance_design=model``): successes; the swing-up time's median
and worst; for ``plan`` the planner's own optimum from the same start (the time its plan
on the controller's model keeps ``|theta| < 0.1 rad`` from) and the worst ratio of the
tracked time to it; how quiet the balance is over the last 3 s of a 10 s run (mean
``|F|`` in % of the force limit, the peak to peak of ``theta``, the worst over the
starts); and the planner's cost: the mean wall time of one plan from these starts (ms,
one thread; measured in this run), from the planner's plan from rest as it plans them and
from the grid of first guesses for comparison, and the CPU time of one receding-horizon
step per run, timed on every replan of these runs (one run at a time).

Then, on MuJoCo, the energy pump, the plan and the replanning, each with either balance
law, over three envelope draws
of ``--samples`` plants (the wide envelope's held-out draw of ``docs/robustness.md``, the
standard envelope's seeds 10 and 11): success with its 95 % Wilson interval, the median
swing-up time, and each study's wall time against the energy pump's in the same run;
and the replanning's cost per run there, timed on every replan of the studies (CPU
time, one core's work; the runs of a study's task replanned in one call, on its threads).
Last, what the wide envelope's failures come from: the held-out draw again, for the
scenarios' default and make_policy's, with each factor of the envelope held at its
nominal value in turn (its spec drawn as ``lo:lo``, so the other values are the draw's),
without sensor noise, and with every factor but the hinge damping held.

Usage: ``python benchmarks/planned_swingup.py [--seeds 5] [--samples 200] [--json PATH]``
(about 10 minutes on 2 cores; ``--samples 0`` leaves the envelopes out)
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from smcsim import scenarios as sc
from smcsim import threads
from smcsim.adapters.policy import make_policy, run_policy
from smcsim.control.planning import SwingUpPlanner
from smcsim.io import atomic_write_json
from smcsim.models.foreign import NAMES, foreign_models, hanging_state, swingup_outcome
from smcsim.plants.cartpole import wrap_angle
from smcsim.plants.mjcf import read_cartpole
from smcsim.study import Study, run_study, summarize
from smcsim.study.envelopes import (
    CARTPOLE_ENVELOPE,
    CARTPOLE_SENSOR_NOISE,
    WIDE_CARTPOLE_ENVELOPE,
    WIDE_CARTPOLE_SENSOR_NOISE,
)

COMMAND = "python benchmarks/planned_swingup.py --json docs/results/planned_swingup.json"
# the balance laws after capture, by label: (balance_law, balance_design, its gains).
# "lqr" is the LQR kept with the capture's weights, "lqr q_x=30" with a stiffer cart
# weight (30 instead of 3, chosen by hand on our pole), "lqr model" weighed by Bryson's
# rule on each model (balance_design=model; ours, not the paper's)
BALANCES = {
    "pid-smc": ("pid-smc", "model", {}),
    "lqr": ("lqr", "weights", {}),
    "lqr q_x=30": ("lqr", "weights", {"lqr_q_x": 30.0}),
    "lqr model": ("lqr", "model", {}),
}
# (swingup_mode, balance): the scenario's defaults (energy, pid-smc), the pump with the
# stiffer LQR, the pump with the LQR designed from the model, the plan and the replanning
# with each LQR kept (plan with lqr model: make_policy's defaults)
MODES = (
    ("energy", "pid-smc"),
    ("energy", "lqr q_x=30"),
    ("energy", "lqr model"),
    ("plan", "pid-smc"),
    ("plan", "lqr"),
    ("plan", "lqr q_x=30"),
    ("plan", "lqr model"),
    ("mpc", "lqr"),
    ("mpc", "lqr model"),
)
# the envelopes' draws: docs/robustness.md's wide held-out draw, the standard envelope's
# seeds 10 and 11 (never used to choose the energy pump's gains)
DRAWS = {
    "wide envelope, held-out draw (seed 1000003)": (
        WIDE_CARTPOLE_ENVELOPE,
        WIDE_CARTPOLE_SENSOR_NOISE,
        1_000_003,
    ),
    "standard envelope, seed 10": (CARTPOLE_ENVELOPE, CARTPOLE_SENSOR_NOISE, 10),
    "standard envelope, seed 11": (CARTPOLE_ENVELOPE, CARTPOLE_SENSOR_NOISE, 11),
}
ENVELOPE_MODES = (
    *((mode, law) for mode in ("energy", "plan", "mpc") for law in ("pid-smc", "lqr")),
    ("energy", "lqr q_x=30"),
    ("plan", "lqr q_x=30"),
    ("energy", "lqr model"),
    ("plan", "lqr model"),
    ("mpc", "lqr model"),
)
ENVELOPE_COLUMNS = [
    "draw",
    "swingup_mode",
    "balance_law",
    "success [95 % CI]",
    "swing-up time median (s)",
    "study wall time (s)",
    "against energy",
]
AS_DRAWN, DAMPING_HELD = "none (as drawn)", "hinge damping (0)"
# the factors' rows also given as values (the docs' prose quotes them), by value name
FACTOR_VALUES = {AS_DRAWN: "drawn", DAMPING_HELD: "damping_held"}
# the wide envelope's factors, each held at its nominal value in turn (its spec drawn as
# ``lo:lo``, so every other value is drawn as before): the labels, and the specs by name
FACTORS = {
    "pole mass, centre of mass and inertia": {
        "true_pole_mass": "*1:1",
        "true_pole_com": "*1:1",
        "true_pole_inertia": "*1:1",
    },
    "cart mass": {"true_cart_mass": "*1:1"},
    DAMPING_HELD: {"true_hinge_damping": "0:0"},
    "slider friction (0)": {"true_slider_friction": "0:0"},
    "motor gain (1)": {"true_motor_gain": "1:1"},
    "delay (0 periods)": {"delay_periods": "0:0"},
}
# the modes the factors are read by: the scenarios' default and make_policy's
FACTOR_MODES = (("energy", "pid-smc"), ("plan", "lqr model"))
FACTOR_COLUMNS = [
    "held at its nominal value (the rest as drawn)",
    *(f"{mode} + {law}: success" for mode, law in FACTOR_MODES),
]
COLUMNS = [
    "model",
    "swingup_mode",
    "balance_law",
    "success",
    "swing-up time median / worst (s)",
    "plan's optimum median (s)",
    "worst tracked / optimum",
    "last 3 s: mean \\|F\\| (% of limit)",
    "last 3 s: θ peak to peak (rad)",
]
QUIET_S = 3.0


def _quiet(time_s: np.ndarray, theta: np.ndarray, force: np.ndarray, limit: float):
    """Mean |F| in % of ``limit`` and theta's peak to peak over the last 3 s."""
    last = time_s >= time_s[-1] - QUIET_S
    return 100.0 * float(np.mean(np.abs(force[last]))) / limit, float(np.ptp(theta[last]))


def _row(model: str, mode: tuple[str, str], outcomes: list[dict]) -> list[str]:
    """A table row from each start's outcome."""
    ups = [o["up"] for o in outcomes if o["up"] is not None]
    plans = [o["plan"] for o in outcomes if o.get("plan") is not None]
    ratios = [o["up"] / o["plan"] for o in outcomes if o["up"] and o.get("plan")]
    quiet = [o for o in outcomes if o["success"]]
    row = [
        model,
        *mode,
        f"{sum(o['success'] for o in outcomes)}/{len(outcomes)}",
        f"{np.median(ups):.2f} / {max(ups):.2f}" if ups else "never",
        f"{np.median(plans):.2f}" if plans else "",
        f"{max(ratios):.3f}" if ratios else "",
        f"{max(o['force_pct'] for o in quiet):.2f}" if quiet else "",
        f"{max(o['theta_ptp'] for o in quiet):.4f}" if quiet else "",
    ]
    print(" | ".join(row), flush=True)
    return row


def _overrides(mode: tuple[str, str]) -> dict:
    """The scenario parameters of a (swingup_mode, balance) pair."""
    law, design, gains = BALANCES[mode[1]]
    return {"swingup_mode": mode[0], "balance_law": law, "balance_design": design, **gains}


def _timed_plan(planner: SwingUpPlanner, state: np.ndarray, plan_ms: dict) -> float:
    """The planner's own up time from ``state`` (s), timing its plan (``"warm"``: from
    its plan from rest, as from these hanging starts) and the grid's plan from the same
    start (``"grid"``: ``warm_band=None``, as after a release with ``plan_departure=inf``)
    on one thread (ms)."""
    grid = dataclasses.replace(planner, warm_band=None)
    planner.rest_plan()  # made once per planner, before the clock starts
    up = None
    with threads.budget(1):
        for label, one in (("warm", planner), ("grid", grid)):
            t0 = time.perf_counter()
            plan = one.plan(state)
            plan_ms.setdefault(label, []).append(1e3 * (time.perf_counter() - t0))
            up = float(plan.up_time[0]) if up is None else up
    return up


def ours(mode: tuple[str, str], seeds: int, plan_ms: dict) -> list[dict]:
    """Our model on MuJoCo (``smcsim run cartpole-swingup``): from rest, then ``seeds``
    perturbed hanging starts."""
    config = sc.load("cartpole-swingup", _overrides(mode))
    rng = np.random.default_rng(0)
    starts = [{}] + [
        {
            "theta0": np.pi + rng.normal(0, 0.05),
            "x0": rng.normal(0, 0.05),
            "theta_dot0": rng.normal(0, 0.1),
            "x_dot0": rng.normal(0, 0.05),
        }
        for _ in range(seeds)
    ]
    out = []
    for start in starts:
        run = config.with_overrides(start)
        setup = sc.build(run, "swingup")
        result = sc.run(run, "swingup")
        m = sc.scenario_metrics(run, result)
        theta = wrap_angle(result.state_of("theta_rad")[0])
        force_pct, ptp = _quiet(result.time, theta, result.applied[0], run["force_limit"])
        outcome = {
            "up": m["swingup_time_s"],
            "success": bool(m["success"]),
            "force_pct": force_pct,
            "theta_ptp": ptp,
        }
        if mode[0] != "energy":
            outcome["plan"] = _timed_plan(setup.controller.planner, setup.spec.x0, plan_ms)
        out.append(outcome)
    return out


def foreign(model, mode: tuple[str, str], seeds: int, plan_ms: dict) -> list[dict]:
    """A foreign model through ``make_policy`` (10 ms control): from rest, then ``seeds``
    perturbed hanging starts."""
    geo = read_cartpole(model, **NAMES)
    out = []
    for seed in range(-1, seeds):
        policy = make_policy(
            model,
            "swingup",
            control_period=0.01,
            swingup_mode=mode[0],
            balance_law=BALANCES[mode[1]][0],
            balance_design=BALANCES[mode[1]][1],
            gains=BALANCES[mode[1]][2] or None,
            **NAMES,
        )
        qpos, qvel = hanging_state(model, geo, np.random.default_rng(max(seed, 0)), noise=seed >= 0)
        run = run_policy(model, policy, duration=10.0, qpos0=qpos, qvel0=qvel)
        up, success = swingup_outcome(run, geo.track_limit)
        theta = wrap_angle(run["state"][:, 1])
        force_pct, ptp = _quiet(run["time"], theta, run["force"], float(geo.force_limit))
        outcome = {"up": up, "success": success, "force_pct": force_pct, "theta_ptp": ptp}
        if mode[0] != "energy":
            state = geo.to_state(qpos[None], qvel[None])
            state[:, 1] = wrap_angle(state[:, 1])
            outcome["plan"] = _timed_plan(policy.controller.planner, state, plan_ms)
        out.append(outcome)
    return out


class ReplanClock:
    """Times every receding-horizon step of ``swingup_mode=mpc`` made in this process (the
    studies here run in it): the CPU time of each :meth:`SwingUpPlanner.replan` call (of
    all its threads: one core's work) and the runs it replanned, by label, as the runs
    meet the plants and states they meet."""

    def __init__(self) -> None:
        self.label = "alone"
        self.seconds: dict[str, float] = {}
        self.runs: dict[str, int] = {}
        replan = SwingUpPlanner.replan

        def timed(planner, state, *args, **kwargs):
            t0 = time.process_time()
            plan = replan(planner, state, *args, **kwargs)
            self.seconds[self.label] = self.seconds.get(self.label, 0.0) + (
                time.process_time() - t0
            )
            self.runs[self.label] = self.runs.get(self.label, 0) + len(state)
            return plan

        SwingUpPlanner.replan = timed

    def ms(self, label: str) -> str:
        """The mean cost of one replan per run (ms) under ``label``."""
        return f"{1e3 * self.seconds[label] / self.runs[label]:.2f} ms"


def envelopes(samples: int, clock: ReplanClock) -> list[list[str]]:
    """Each draw's study (MuJoCo) for each mode of :data:`ENVELOPE_MODES`: success with
    its Wilson interval, the median swing-up time, the study's wall time and its ratio to
    the energy pump's."""
    rows = []
    for label, (envelope, noise, seed) in DRAWS.items():
        base = None
        for mode, law in ENVELOPE_MODES:
            overrides = {**noise, **_overrides((mode, law))}
            study = Study("cartpole-swingup", overrides, ("swingup",), envelope, samples, seed)
            clock.label = "study"
            t0 = time.perf_counter()
            out = run_study(study)
            wall = time.perf_counter() - t0
            base = wall if base is None else base
            entry = summarize(out.rows, out.design, ("swingup",), "final_max_abs_theta_rad")
            s = entry["swingup"]
            lo, hi = s["success_rate_95ci"]
            times = [r["swingup_time_s"] for r in out.rows if r["success"]]
            rows.append(
                [
                    label,
                    mode,
                    law,
                    f"{100 * s['success_rate']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]",
                    f"{np.median(times):.2f}" if times else "never",
                    f"{wall:.0f}",
                    f"{wall / base:.1f}x",
                ]
            )
            print(" | ".join(rows[-1]), flush=True)
    return rows


def _held(envelope: tuple[str, ...], specs: dict[str, str]) -> tuple[str, ...]:
    """``envelope`` with the parameters of ``specs`` drawn from those specs instead."""
    out = []
    for entry in envelope:
        name = entry.split("=", 1)[0]
        out.append(f"{name}={specs[name]}" if name in specs else entry)
    return tuple(out)


def factors(samples: int, values: dict[str, str]) -> list[list[str]]:
    """Success on the wide envelope's held-out draw for :data:`FACTOR_MODES`, as drawn, with
    each of :data:`FACTORS` held at its nominal value in turn, without sensor noise, and
    with every factor but the hinge damping held; each mode's success with the hinge
    damping held at 0 and as drawn also as ``values["damping_held_MODE"]`` and
    ``values["drawn_MODE"]``."""
    envelope, noise, seed = DRAWS["wide envelope, held-out draw (seed 1000003)"]
    every = {name: spec for specs in FACTORS.values() for name, spec in specs.items()}
    damping = {k: v for k, v in every.items() if k != "true_hinge_damping"}
    cases = {
        AS_DRAWN: (envelope, noise),
        **{label: (_held(envelope, specs), noise) for label, specs in FACTORS.items()},
        "sensor noise (0)": (envelope, {}),
        "all but the hinge damping, and no noise": (_held(envelope, damping), {}),
    }
    rows = []
    for label, (held, sensed) in cases.items():
        row = [label]
        for mode in FACTOR_MODES:
            overrides = {**sensed, **_overrides(mode)}
            out = run_study(Study("cartpole-swingup", overrides, ("swingup",), held, samples, seed))
            row.append(f"{100 * np.mean([r['success'] for r in out.rows]):.1f} %")
            if label in FACTOR_VALUES:
                values[f"{FACTOR_VALUES[label]}_{mode[0]}"] = row[-1]
        rows.append(row)
        print(" | ".join(row), flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="perturbed starts per model")
    parser.add_argument(
        "--samples", type=int, default=200, help="plants per envelope draw (0: none)"
    )
    parser.add_argument("--json", metavar="PATH", help="write the table for the docs")
    args = parser.parse_args()
    if not 0 <= args.seeds <= 1000:
        parser.error(f"--seeds must be in [0, 1000], got {args.seeds}")
    if not 0 <= args.samples <= 100_000:
        parser.error(f"--samples must be in [0, 100000], got {args.samples}")
    rows, plan_ms = [], {}
    clock = ReplanClock()
    for mode in MODES:
        rows.append(_row("ours (MuJoCo, smcsim run)", mode, ours(mode, args.seeds, plan_ms)))
        for name, model in foreign_models().items():
            rows.append(_row(name, mode, foreign(model, mode, args.seeds, plan_ms)))
    values = {
        "plan_ms": f"{np.mean(plan_ms['warm']):.0f} ms",
        "grid_plan_ms": f"{np.mean(plan_ms['grid']):.0f} ms",
        "replan_ms_1": clock.ms("alone"),
    }
    print(
        f"one plan from a hanging start: {values['plan_ms']} (from the grid: "
        f"{values['grid_plan_ms']}) on average over {len(plan_ms['warm'])} starts"
    )
    print(f"one replan per run, the models' runs one at a time: {values['replan_ms_1']}")
    tables = {"modes": {"columns": COLUMNS, "rows": rows}}
    if args.samples:
        drawn = envelopes(args.samples, clock)
        tables["envelopes"] = {"columns": ENVELOPE_COLUMNS, "rows": drawn}
        values["replan_ms_study"] = clock.ms("study")
        print(f"one replan per run, in the envelope studies' batches: {values['replan_ms_study']}")
        tables["factors"] = {"columns": FACTOR_COLUMNS, "rows": factors(args.samples, values)}
    if args.json:
        atomic_write_json(args.json, {"command": COMMAND, "tables": tables, "values": values})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
