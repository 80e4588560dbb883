"""``smcsim robust``: a model-mismatch robustness study from the command line."""

from __future__ import annotations

import argparse
from typing import Any

from smcsim import scenarios as sc
from smcsim.cli.common import (
    add_backend_options,
    add_plant_option,
    add_set_option,
    add_vary_options,
    check_outputs,
    flat,
    note,
    parse_sets,
    plant_override,
    print_table,
    read_gains,
)
from smcsim.cli.progress import bar
from smcsim.cli.report import format_value, unit_of
from smcsim.cli.trace import Trace, add_trace_options
from smcsim.io import atomic_write_json

__all__ = ["add_robust_parser", "cmd_robust"]

HELP = (
    "Monte Carlo and grid studies of a true plant the controller does not know: success "
    "rate with a 95 % Wilson interval, metric quantiles and the worst samples, per "
    "controller, on the same samples. --vary name=lo:hi (uniform), name=lo:hi:n (grid), "
    "name=a,b,c (list), name=*lo:hi (relative to the nominal value)."
)


def add_robust_parser(sub) -> None:
    p = sub.add_parser(
        "robust", help="robustness study against a mismatched plant", description=HELP
    )
    p.add_argument("scenario", help=f"one of: {', '.join(sc.SCENARIOS)}")
    p.add_argument(
        "--controller",
        nargs="+",
        action="append",
        default=[],
        metavar="NAME",
        help="controllers (repeatable; swingup+LAW for the swing-up with balance law LAW); "
        "default: the scenario's",
    )
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="MODULE:FACTORY",
        help="a user's policy (repeatable): FACTORY(config) returns a callable from a batch "
        "of observations to actions in [-1, 1], the spaces of the Gymnasium environments; "
        "judged beside --controller on the same samples",
    )
    p.add_argument("--gains", metavar="PATH", help="best_gains of a 'smcsim tune --json' file")
    add_vary_options(p, "Monte Carlo draws per grid cell (needed with name=lo:hi)")
    p.add_argument("--seed", type=int, default=0, help="the study's seed (default 0)")
    p.add_argument(
        "--chunk",
        type=int,
        default=200,
        help="samples per engine call and per CSV write (default 200)",
    )
    add_backend_options(p, "study's chunks")
    p.add_argument("--csv", metavar="PATH", help="per-sample rows, written as chunks finish")
    p.add_argument("--resume", action="store_true", help="continue the study in --csv")
    p.add_argument("--json", metavar="PATH", help="write the summary as JSON (atomically)")
    p.add_argument("--plot", metavar="PNG", help="draw the success map or curve (matplotlib)")
    p.add_argument(
        "--worst",
        type=int,
        default=3,
        help="worst samples per controller traced with --rrd (default 3)",
    )
    add_set_option(p, " of the nominal study")
    add_plant_option(p, " of the study")
    add_trace_options(p)
    p.set_defaults(func=cmd_robust)


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}"


def _print_summary(outcome, summary: dict[str, Any], primary: str, unit: str) -> None:
    print(
        f"study {outcome.study.scenario}: {outcome.design.size} samples x "
        f"{len(outcome.study.controllers)} controllers on {outcome.backend}, "
        f"{outcome.wall_s:.1f} s ({outcome.tasks_run} tasks run)"
    )
    header = [
        "controller",
        "success %",
        "95 % CI",
        "statuses",
        f"{primary} median / p95 / worst ({unit})",
    ]
    lines = [header]
    for name, s in summary.items():
        lo, hi = s["success_rate_95ci"]
        stats = s["metrics"].get(primary, {})
        spread = " / ".join(format_value(primary, stats.get(k)) for k in ("median", "p95", "worst"))
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(s["statuses"].items()))
        lines.append([name, _pct(s["success_rate"]), f"[{_pct(lo)}, {_pct(hi)}]", statuses, spread])
    print_table(lines)
    for name, s in summary.items():
        worst = s["worst_sample"]
        if worst and outcome.design.values:
            values = ", ".join(f"{k}={format_value(k, v)}" for k, v in worst["values"].items())
            print(f"  worst {name}: sample {worst['sample']} ({worst['status']}): {values}")
    if outcome.design.axes:
        _print_cells(outcome, summary)


def _print_cells(outcome, summary: dict[str, Any]) -> None:
    axes = [name for name, _ in outcome.design.axes]
    names = list(summary)
    header = [*axes, *(f"{n} %" for n in names)]
    lines = [header]
    tables = [summary[n]["cells"] for n in names]
    for k, cell in enumerate(tables[0]):
        lines.append(
            [format_value(a, cell[a]) for a in axes] + [_pct(t[k]["success_rate"]) for t in tables]
        )
    print("  success by cell:")
    print_table(lines, indent="    ")


def cmd_robust(args: argparse.Namespace) -> int:
    from smcsim.adapters.external import POLICY
    from smcsim.study import Study, build_setup, controller_config, run_study, summarize

    nominal = sc.load(args.scenario)
    laws = tuple(flat(args.controller))
    policies = tuple(POLICY + p for p in args.policy)
    if not laws and not policies:
        laws = (nominal.scenario.default_controller,)
    controllers = laws + policies
    gains = read_gains(args.gains, args.scenario, laws) if laws else {}
    if args.gains and not laws:
        raise ValueError("--gains applies to a --controller; give one (policies take none)")
    sets = parse_sets(args.set)
    overrides = {**gains, **sets, **plant_override(args.plant, args.scenario, sets)}
    config = sc.load(args.scenario, overrides)
    study = Study(
        args.scenario,
        overrides,
        controllers,
        tuple(flat(args.vary)),
        args.samples,
        args.seed,
        args.chunk,
    )
    design = study.design()  # every name and value is checked before any output or run
    check_outputs(args, "json", "csv", "plot")
    if args.plot:
        from smcsim.study.plot import check_plot

        check_plot(design)
    if args.worst < 0:
        raise ValueError(f"--worst must be >= 0, got {args.worst}")
    with Trace(args, config.scenario.family.view) as trace:
        total = len(study.tasks(design.size))
        with bar(f"robust {config.name}", total, unit="chunk") as progress:
            wins = {"ok": 0, "n": 0}

            def on_task(task, rows, done, total) -> None:
                wins["ok"] += sum(bool(r["success"]) for r in rows)
                wins["n"] += len(rows)
                progress.update(1)
                progress.set_postfix(success=f"{100 * wins['ok'] / max(wins['n'], 1):.1f}%")

            outcome = run_study(
                study,
                workers=args.workers,
                scheduler=args.scheduler,
                dask_local=args.dask_local,
                threads=args.threads,
                csv=args.csv,
                resume=args.resume,
                on_task=on_task,
                design=design,
                connect_timeout=args.connect_timeout,
                on_note=note,
            )
            progress.update(total - progress.n)
        primary = config.scenario.primary_metric
        summary = summarize(outcome.rows, outcome.design, controllers, primary)
        spec = build_setup(*controller_config(config, controllers[0])).spec
        _print_summary(outcome, summary, primary, unit_of(primary, spec) or "-")
        if args.csv:
            print(f"wrote {args.csv}")
        if args.json:
            atomic_write_json(
                args.json,
                {
                    "study": study.to_json(),
                    "backend": outcome.backend,
                    "wall_time_s": outcome.wall_s,
                    "samples": outcome.design.size,
                    "primary_metric": primary,
                    "summary": summary,
                },
            )
            print(f"wrote {args.json}")
        if args.plot:
            from smcsim.study.plot import plot_study

            plot_study(args.plot, outcome, summary)
            print(f"wrote {args.plot}")
        if trace.recording is not None:
            from smcsim.study.traces import log_study

            log_study(trace, outcome, summary, primary, args.worst)
    return 0
