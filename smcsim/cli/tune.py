"""``smcsim tune``: the paper's offline gain tuning from the command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim.cli.common import add_set_option, check_outputs, flat, parse_pairs, parse_sets
from smcsim.cli.progress import bar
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


def _floats(items: Sequence[str], option: str) -> dict[str, float]:
    out = {}
    for name, text in parse_pairs(items, option).items():
        try:
            out[name] = float(text)
        except ValueError:
            raise ValueError(f"{option} {name}= expects a number, got {text!r}") from None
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
    p.add_argument(
        "--weights",
        nargs="+",
        action="append",
        default=[],
        metavar="TERM=W",
        help="extra cost terms: reach, tv, effort, chatter (the control TV after the "
        "transient), ptp (the error's peak-to-peak over the final success window)",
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
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoint", metavar="PATH", help="write a checkpoint every iteration")
    p.add_argument("--resume", action="store_true", help="continue from --checkpoint")
    p.add_argument("--json", metavar="PATH", help="write the result as JSON (atomically)")
    add_set_option(p)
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
            f"  cost (held-out)         tuned {_held_out(val, 'best', cases)}  "
            f"paper {_held_out(val, 'paper', cases)}"
        )
    print(f"  optimiser share of wall time {100 * report['optimizer_time_fraction']:.1f} %")
    capping = report["capping"]
    if capping["enabled"] and capping["periods_simulated_fraction"] is not None:
        print(
            f"  capping: {capping['points_stopped_early']} points stopped at their particle's "
            f"best, {100 * capping['periods_simulated_fraction']:.0f} % of control periods "
            "simulated"
        )


def cmd_tune(args: argparse.Namespace) -> int:
    from smcsim.tuning import tune
    from smcsim.tuning.problem import default_params

    config = sc.load(args.scenario, parse_sets(args.set))
    config, controller = sc.resolve_controller(config, args.controller)
    params = args.params.split(",") if args.params else list(default_params(controller, config))
    log = args.log.split(",") if args.log else None
    cost = args.cost or ("swingup" if config.scenario.swingup_criteria else "ise")
    cases = [parse_pairs(group, "--case") for group in args.case] or [{}]
    check_outputs(args, "json", "checkpoint")
    if args.resume and not args.checkpoint:
        raise ValueError("--resume needs --checkpoint PATH")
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
                weights=_floats(flat(args.weights), "--weights"),
                checkpoint=args.checkpoint,
                resume=args.resume,
                on_iteration=on_iteration,
                cap=args.cap,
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
    if not np.isfinite(report["best_cost"]) or report["best_cost"] >= report["penalty"]:
        print("warning: no feasible point was found", file=sys.stderr)
        return 1
    return 0
