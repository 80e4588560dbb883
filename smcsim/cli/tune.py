"""``smcsim tune``: the paper's offline gain tuning from the command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim.cli.common import (
    add_backend_options,
    add_plant_option,
    add_set_option,
    add_vary_options,
    add_weights_option,
    check_outputs,
    flat,
    note,
    parse_floats,
    parse_pairs,
    parse_sets,
    plant_override,
    print_table,
    read_gains,
)
from smcsim.cli.progress import bar
from smcsim.cli.report import format_value
from smcsim.cli.trace import Trace, add_trace_options
from smcsim.io import atomic_write_json

__all__ = ["add_tune_parser", "cmd_tune"]


def _bounds(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    out = {}
    for name, text in parse_pairs(items, "--bounds").items():
        lo, sep, hi = text.partition(":")
        try:
            out[name] = (float(lo), float(hi))
        except ValueError:
            raise ValueError(f"--bounds {name}= expects lo:hi, got {text!r}") from None
        if not sep:
            raise ValueError(f"--bounds {name}= expects lo:hi, got {text!r}")
    return out


def add_tune_parser(sub) -> None:
    from smcsim.tuning import METHODS

    p = sub.add_parser(
        "tune",
        help="tune a controller's gains (the paper's MPSO, PSO, DE or CMA-ES)",
        description="Tune gains offline on a scenario; defaults are the paper's budget "
        "(50 particles, 5 subpopulations, 90 iterations) and cost (ISE, eq. 17).",
    )
    p.add_argument("scenario", help=f"one of: {', '.join(sc.SCENARIOS)}")
    p.add_argument(
        "--controller", default=None, help="controller to tune (default: the scenario's)"
    )
    p.add_argument("--optimizer", default="mpso", choices=METHODS)
    p.add_argument("--particles", type=int, default=50, help="population size (default 50)")
    p.add_argument("--iters", type=int, default=90, help="iterations (default 90)")
    p.add_argument(
        "--subpops",
        type=int,
        default=None,
        help="MPSO subpopulations (mpso: default 5, at most --particles; mpso-literal: "
        "default 1, eq. 14's global best)",
    )
    p.add_argument("--params", default=None, help="comma-separated gains to tune")
    p.add_argument("--bounds", nargs="+", action="append", default=[], metavar="NAME=LO:HI")
    p.add_argument(
        "--bounds-preset",
        choices=("paper",),
        default=None,
        help="paper: [-5, 5] for every parameter, linear (Section III)",
    )
    p.add_argument("--log", default=None, help="comma-separated parameters searched in log10")
    p.add_argument(
        "--cost",
        choices=("ise", "swingup"),
        default=None,
        help="ise (eq. 17; default) or swingup (default for cartpole-swingup)",
    )
    add_weights_option(
        p,
        "extra cost terms: reach, tv, effort, chatter (the control TV after the "
        "transient), ptp (the error's peak-to-peak over the final success window), cart "
        "(int x^2 dt, the cart's excursion; cart-pole only)",
    )
    p.add_argument(
        "--case",
        nargs="+",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a tuning case (repeatable); the costs of all cases are averaged",
    )
    p.add_argument(
        "--cap",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="stop a point's runs once it cannot beat its particle's best: the same result "
        "from fewer simulated periods (default: on for a swarm on cost ise, where it is exact)",
    )
    add_vary_options(
        p,
        "plants drawn per grid cell to tune over (M; needed with name=lo:hi): every point of "
        "every iteration sees the same M plants",
    )
    p.add_argument(
        "--risk",
        default="mean",
        metavar="mean|cvar:Q|worst",
        help="one cost of a point's costs on its plants or cases: the mean (default), the "
        "CVaR of the worst fraction Q, or the worst",
    )
    p.add_argument(
        "--holdout",
        type=int,
        default=None,
        metavar="N",
        help="held-out plants per grid cell from the --vary distribution (default 200)",
    )
    p.add_argument(
        "--holdout-seed",
        type=int,
        default=None,
        help="the held-out draw's seed (default: --seed + 1000003)",
    )
    p.add_argument(
        "--holdout-every",
        type=int,
        default=None,
        metavar="K",
        help="also judge the best gains so far on the held-out draw every K iterations "
        "(default: at the end only)",
    )
    p.add_argument(
        "--gains",
        nargs="+",
        action="append",
        default=[],
        metavar="PATH",
        help="gains of 'smcsim tune --json' files to judge on the held-out draw beside the "
        "tuned and the paper's (repeatable)",
    )
    p.add_argument("--seed", type=int, default=0, help="the optimiser's and the plants' seed")
    add_backend_options(p, "points of each iteration")
    p.add_argument("--checkpoint", metavar="PATH", help="write a checkpoint every iteration")
    p.add_argument("--resume", action="store_true", help="continue from --checkpoint")
    p.add_argument("--json", metavar="PATH", help="write the result as JSON (atomically)")
    add_set_option(p)
    add_plant_option(p, " tuned on")
    add_trace_options(p)
    p.set_defaults(func=cmd_tune)


def _cost(value: float, penalty: float) -> str:
    return "failed (penalty)" if value >= penalty else f"{value:.5g}"


def _held_out(validation: dict[str, Any], name: str, cases: int) -> str:
    """``mean M over K of N cases (F failed)``: a failure is counted, never averaged."""
    failed, mean = validation[f"{name}_failed"], validation[f"{name}_mean"]
    if mean is None:
        return f"all {cases} cases failed"
    text = f"mean {mean:.5g} over {cases - failed} of {cases} cases"
    return text + (f" ({failed} failed)" if failed else "")


def _print_report(report: dict[str, Any]) -> None:
    print(
        f"scenario {report['scenario']}, controller {report['controller']}, optimizer "
        f"{report['optimizer']}: {report['evaluations']} evaluations in "
        f"{report['wall_time_s']:.1f} s ({report['status']})"
    )
    names = report["params"]
    width = max(len(n) for n in names)
    print(f"  {'gain':{width}s}  {'tuned':>11s}  {'paper':>11s}")
    for n in names:
        print(f"  {n:{width}s}  {report['best_gains'][n]:11.5g}  {report['paper_gains'][n]:11.5g}")
    val = report["validation"]
    best, paper = report["best_cost"], report["paper_cost"]
    floor = report["penalty"]
    print(f"  cost (tuning cases)     tuned {_cost(best, floor)}  paper {_cost(paper, floor)}")
    if val["cases"]:
        cases = len(val["cases"])
        print(
            f"  cost (validation cases) tuned {_held_out(val, 'best', cases)}  "
            f"paper {_held_out(val, 'paper', cases)}"
        )
    if report["holdout"] is not None:
        _print_holdout(report)
    print(f"  optimiser share of wall time {100 * report['optimizer_time_fraction']:.1f} %")
    capping = report["capping"]
    if capping["enabled"] and capping["periods_simulated_fraction"] is not None:
        print(
            f"  capping: {capping['points_stopped_early']} points stopped at their particle's "
            f"best, {100 * capping['periods_simulated_fraction']:.0f} % of control periods "
            "simulated"
        )


def _print_holdout(report: dict[str, Any]) -> None:
    from smcsim.tuning.robust import success_line

    holdout, floor = report["holdout"], report["penalty"]
    nominal = report["nominal_cost"]
    print(
        f"  tuned over {len(report['cases'])} plants ({', '.join(holdout['vary'])}), risk "
        f"{report['risk']}"
    )
    print(
        f"  cost (nominal plant)    tuned {_cost(nominal['tuned'], floor)}  "
        f"paper {_cost(nominal['paper'], floor)}"
    )
    primary = report["primary_metric"]
    print(
        f"  held-out draw: {holdout['holdout']} plants per cell, seed {holdout['holdout_seed']} "
        f"(smcsim robust --gains FILE --vary ... --samples {holdout['holdout']} --seed "
        f"{holdout['holdout_seed']} reproduces it)"
    )
    lines = [["gains", "success", f"risk {report['risk']}", f"{primary} median / p95"]]
    for label, entry in holdout["gains"].items():
        stats = entry["metrics"].get(primary, {})
        spread = " / ".join(format_value(primary, stats.get(k)) for k in ("median", "p95"))
        risk = entry["risk_cost"]
        lines.append(
            [label, success_line(entry), "failed runs" if risk is None else f"{risk:.5g}", spread]
        )
    print_table(lines, indent="    ")


def _robust_options(args: argparse.Namespace, config, controller: str):
    """The envelope, compared gains and backend of the command line (checked)."""
    from smcsim.tuning.parallel import Backend
    from smcsim.tuning.robust import Envelope

    vary = flat(args.vary)
    holdout_options = {
        "--samples": args.samples,
        "--holdout": args.holdout,
        "--holdout-seed": args.holdout_seed,
        "--holdout-every": args.holdout_every,
        "--gains": args.gains or None,
    }
    if args.holdout_every is not None and args.holdout_every < 1:
        raise ValueError(
            f"--holdout-every must be a whole number >= 1, got {args.holdout_every} "
            "(leave it out to judge at the end only)"
        )
    envelope = None
    if vary:
        envelope = Envelope(
            tuple(vary),
            args.samples,
            200 if args.holdout is None else args.holdout,
            args.holdout_seed,
            args.holdout_every or 0,
        )
    else:
        given = [k for k, v in holdout_options.items() if v is not None]
        if given:
            raise ValueError(f"{given[0]} needs --vary (the distribution of plants)")
    compare = {}
    for path in flat(args.gains):
        compare[path] = read_gains(path, config.name, (controller,))
    backend = Backend(
        args.workers, args.scheduler, args.dask_local, args.connect_timeout, args.threads
    )
    return envelope, compare, backend


def cmd_tune(args: argparse.Namespace) -> int:
    from smcsim.tuning import tune
    from smcsim.tuning.problem import default_params

    sets = parse_sets(args.set)
    config = sc.load(args.scenario, {**sets, **plant_override(args.plant, args.scenario, sets)})
    config, controller = sc.resolve_controller(config, args.controller)
    params = args.params.split(",") if args.params else list(default_params(controller, config))
    sc.check_gains_read([(config, controller)], [*sc.overrides_of(config), *params])
    log = args.log.split(",") if args.log else None
    cost = args.cost or ("swingup" if config.scenario.swingup_criteria else "ise")
    cases = [parse_pairs(group, "--case") for group in args.case] or [{}]
    check_outputs(args, "json", "checkpoint")
    if args.resume and not args.checkpoint:
        raise ValueError("--resume needs --checkpoint PATH")
    envelope, compare, backend = _robust_options(args, config, controller)
    if args.resume and not Path(args.checkpoint).exists():
        note(f"--resume: {args.checkpoint} does not exist yet; starting the tuning afresh")
    with Trace(args, config.scenario.family.view) as trace:
        with bar(f"tune {config.name}", args.iters, unit="it") as progress:

            def on_iteration(entry: dict[str, float]) -> None:
                progress.update(1)
                progress.set_postfix(best=f"{entry['best']:.4g}", mean=f"{entry['mean']:.4g}")

            report, result, problem = tune(
                config,
                controller,
                params=params,
                method=args.optimizer,
                particles=args.particles,
                iters=args.iters,
                subpops=args.subpops,
                seed=args.seed,
                bounds=_bounds(flat(args.bounds)),
                log=log,
                preset=args.bounds_preset,
                cases=cases,
                cost=cost,
                weights=parse_floats(flat(args.weights), "--weights"),
                checkpoint=args.checkpoint,
                resume=args.resume,
                on_iteration=on_iteration,
                cap=args.cap,
                risk=args.risk,
                envelope=envelope,
                compare=compare,
                backend=backend,
            )
        _print_report(report)
        if args.json:
            atomic_write_json(args.json, report)
            print(f"wrote {args.json}")
        if trace.recording is not None:
            from smcsim.sim.engine import simulate
            from smcsim.viz.tuning import log_tuning

            setup = sc.build(config.with_overrides(report["best_gains"]), controller)
            run = simulate(setup.spec, setup.controller)
            log_tuning(trace.recording.stream, report, result, problem.space)
            trace.log(setup, run, f"tuned-{controller}")
            if envelope is not None:
                _log_worst_held_out(trace, report, problem, controller, envelope)
    if not np.isfinite(report["best_cost"]) or report["best_cost"] >= report["penalty"]:
        print("warning: no feasible point was found", file=sys.stderr)
        return 1
    return 0


def _log_worst_held_out(trace: Trace, report: dict[str, Any], problem, controller: str, envelope):
    """The tuned gains' worst held-out sample, as a trace beside the tuned run."""
    from smcsim.study.core import sample_run
    from smcsim.tuning.robust import held_out_study

    worst = report["holdout"]["gains"]["tuned"]["worst_sample"]
    if worst is None:
        return
    study = held_out_study(
        problem.config, controller, envelope, report["seed"], report["best_gains"]
    )
    setup, run = sample_run(study, study.design(), controller, worst["sample"])
    trace.log(setup, run, f"held-out-worst-{worst['sample']}")
