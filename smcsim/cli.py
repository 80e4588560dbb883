"""The smcsim command line: list, run and compare.

Errors are one line on stderr and exit status 2, never a traceback; every output path is
checked before any simulation starts. Traces go to Rerun only when asked (``--rrd``,
``--serve``, ``--connect``); nothing ever spawns a viewer window.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from smcsim import __version__
from smcsim import scenarios as sc
from smcsim.cli_robust import add_robust_parser, read_gains
from smcsim.cli_trace import Trace, add_trace_options
from smcsim.cli_tune import add_tune_parser, flat, parse_pairs
from smcsim.controllers import CONTROLLERS
from smcsim.engine import simulate
from smcsim.io import atomic_write_json, check_output_path
from smcsim.progress import fraction_callback
from smcsim.report import applicable, format_value, metric_lines, unit_of

__all__ = ["main"]

DESCRIPTION = (
    "smcsim: PID-type sliding mode control on MuJoCo and analytic plants. "
    "Commands: list, run, compare, tune, robust, figures."
)
TABLE_KEYS = (
    "rise_time_s",
    "settling_time_s",
    "ise",
    "control_tv",
    "control_tv_steady",
    "max_abs_u",
    "max_abs_cart_position_m",
)
TRACKING_TABLE_KEYS = ("rmse", "max_abs_error", "iae", "control_tv_steady", "max_abs_u")
SWINGUP_TABLE_KEYS = (
    "swingup_time_s",
    "max_abs_cart_position_m",
    "success",
    "control_tv_steady",
    "max_abs_u",
)


def _parse_sets(groups: Sequence[Sequence[str]] | Sequence[str]) -> dict[str, str]:
    """``--set a=1 b=2 --set c=3`` (each group a list of pairs) as a dict."""
    return parse_pairs(flat(groups), "--set")


def _check_outputs(args: argparse.Namespace) -> None:
    """Every output path, before any work starts."""
    if getattr(args, "json", None):
        check_output_path(args.json, "--json")
    if getattr(args, "rrd", None):
        check_output_path(args.rrd, "--rrd")


def _run_one(
    config: sc.ScenarioConfig, controller: str, label: str
) -> tuple[sc.Setup, Any, dict[str, Any]]:
    setup = sc.build(config, controller)
    with fraction_callback(f"{config.name} {label}") as progress:
        result = simulate(setup.spec, setup.controller, progress=progress)
    if result.status[0].value != "ok":
        t_end = result.time[max(int(result.valid_samples[0]) - 1, 0)]
        print(
            f"warning: {label} run {result.status[0].value} at t = {t_end:.3f} s; "
            "metrics cover the data up to then",
            file=sys.stderr,
        )
    for message in result.warnings:
        print(f"warning: {label}: MuJoCo: {message}", file=sys.stderr)
    return setup, result, sc.scenario_metrics(config, result)


def cmd_list(args: argparse.Namespace) -> int:
    config = sc.load(args.params) if args.params else None  # an unknown name: only the error
    print("scenarios:")
    for name, scen in sc.SCENARIOS.items():
        print(f"  {name:20s} {scen.description}")
    print("controllers:")
    for name, doc in CONTROLLERS.items():
        print(f"  {name:20s} {doc}")
    print(
        f"  {'swingup':20s} cart-pole only: energy swing-up, capture and balance by "
        "balance_law, cart kept on its track"
    )
    if config is not None:
        print(f"parameters of {args.params} (--set key=value):")
        for key, param in sorted(config.scenario.schema().items()):
            print(f"  {key:18s} = {_fmt_param(config[key]):>10s}  {param.describe()}")
    return 0


def _fmt_param(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _print_metrics(config: sc.ScenarioConfig, result, metrics: dict[str, Any]) -> None:
    lines = list(metric_lines(metrics, result, step_response=config.scenario.step_response))
    width = max(len(k) for k, _, _ in lines)
    vwidth = max(len(v) for _, v, _ in lines)
    for key, value, unit in lines:
        print(f"  {key:{width}s}  {value:>{vwidth}s} {unit}".rstrip())


def _load(args: argparse.Namespace, controllers: Sequence[str]) -> sc.ScenarioConfig:
    """The scenario with ``--gains FILE`` (a tune result of this scenario and one of
    ``controllers``) and then ``--set`` applied."""
    gains = read_gains(getattr(args, "gains", None), args.scenario, controllers)
    config = sc.load(args.scenario, gains)
    return config.with_overrides(_parse_sets(args.set))


def _print_success_note(config: sc.ScenarioConfig) -> None:
    note = sc.success_note(config)
    if note:
        print(f"note: {note}", file=sys.stderr)


def cmd_run(args: argparse.Namespace) -> int:
    _, controller = sc.resolve_controller(sc.load(args.scenario), args.controller)
    config, controller = sc.resolve_controller(_load(args, [controller]), args.controller)
    _check_outputs(args)
    trace = Trace(args, config.scenario.plant)
    try:
        setup, result, metrics = _run_one(config, controller, controller)
        status = result.status[0].value
        out_units = result.output_units or "model units"
        ctrl_units = result.control_units or "model units"
        print(f"scenario {config.name}, controller {controller}: status {status}")
        print(f"(output in {out_units}, control in {ctrl_units})")
        _print_metrics(config, result, metrics)
        _print_success_note(config)
        if args.json:
            atomic_write_json(
                args.json,
                {
                    "scenario": config.name,
                    "controller": controller,
                    "parameters": dict(config.values),
                    "status": status,
                    "warnings": list(result.warnings),
                    "units": {"output": result.output_units, "control": result.control_units},
                    "metrics": metrics,
                    "success_note": sc.success_note(config),
                },
            )
            print(f"wrote {args.json}")
        trace.log(setup, result, controller)
    except BaseException:
        trace.abort()
        raise
    trace.close()
    return 0 if status == "ok" else 1


def compare_runs(config: sc.ScenarioConfig) -> list[tuple[str, sc.ScenarioConfig, str]]:
    """``(label, config, controller)`` for each run of ``smcsim compare``.

    A swing-up scenario compares the balance laws used after capture; the others compare
    the four controllers of the paper's Table 2.
    """
    if config.scenario.default_controller == "swingup":
        return [
            (f"swingup+{law}", config.with_overrides({"balance_law": law}), "swingup")
            for law in CONTROLLERS
        ]
    return [(name, config, name) for name in CONTROLLERS]


def _table_keys(config: sc.ScenarioConfig) -> tuple[str, ...]:
    if config.scenario.swingup_criteria:
        return SWINGUP_TABLE_KEYS
    if not config.scenario.step_response:
        return TRACKING_TABLE_KEYS
    return TABLE_KEYS


def cmd_compare(args: argparse.Namespace) -> int:
    nominal = sc.load(args.scenario)
    config = _load(args, [controller for _, _, controller in compare_runs(nominal)])
    paper = config.scenario.paper_table or {}
    keys = _table_keys(config)
    _check_outputs(args)
    trace = Trace(args, config.scenario.plant)
    rows: dict[str, dict[str, Any]] = {}
    try:
        last = None
        for label, run_config, controller in compare_runs(config):
            setup, result, metrics = _run_one(run_config, controller, label)
            rows[label] = {
                "status": result.status[0].value,
                "warnings": list(result.warnings),
                "metrics": metrics,
                "paper": paper.get(label),
            }
            trace.log(setup, result, label)
            last = result
        # a column only where it applies to the plant (no cart position on the tank)
        keys = [k for k in keys if k in applicable(keys, last, step_response=True)]
        header = ["controller", "status"]
        header += [f"{k} ({unit_of(k, last)})" if unit_of(k, last) else k for k in keys]
        if paper:
            header += ["paper rise_time_s (s)", "paper settling_time_s (s)"]
        lines = [header]
        for label, row in rows.items():
            line = [label, row["status"], *(format_value(k, row["metrics"][k]) for k in keys)]
            if paper:
                p = row["paper"] or {}
                line += [
                    format_value("rise_time_s", p.get("rise_time_s")) if p else "-",
                    format_value("settling_time_s", p.get("settling_time_s")) if p else "-",
                ]
            lines.append(line)
        widths = [max(len(str(r[i])) for r in lines) for i in range(len(header))]
        print(f"scenario {config.name}")
        for r in lines:
            print("  " + "  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)))
        _print_success_note(config)
        if args.json:
            atomic_write_json(
                args.json,
                {"scenario": config.name, "parameters": dict(config.values), "controllers": rows},
            )
            print(f"wrote {args.json}")
    except BaseException:
        trace.abort()
        raise
    trace.close()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smcsim", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"smcsim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list scenarios and controllers")
    p.add_argument("--params", metavar="SCENARIO", help="also list a scenario's parameters")
    p.set_defaults(func=cmd_list)
    for name, func, helptext in (
        ("run", cmd_run, "simulate one scenario with one controller"),
        ("compare", cmd_compare, "all controllers (or balance laws) on one scenario"),
    ):
        p = sub.add_parser(name, help=helptext, description=helptext)
        p.add_argument("scenario", help=f"one of: {', '.join(sc.SCENARIOS)}")
        if name == "run":
            p.add_argument(
                "--controller",
                default=None,
                help="controller name (default: the scenario's own); one of: "
                f"{', '.join((*CONTROLLERS, 'swingup'))}",
            )
        p.add_argument(
            "--set",
            action="append",
            nargs="+",
            default=[],
            metavar="KEY=VALUE",
            help="override scenario parameters (--set a=1 b=2; repeatable); see "
            "'smcsim list --params SCENARIO'",
        )
        p.add_argument("--json", metavar="PATH", help="write the results as JSON (atomically)")
        p.add_argument(
            "--gains",
            metavar="PATH",
            help="run with the best_gains of a 'smcsim tune --json' file (before --set)",
        )
        add_trace_options(p)
        p.set_defaults(func=func)
    add_tune_parser(sub, add_trace_options)
    add_robust_parser(sub, add_trace_options)
    p = sub.add_parser("figures", help="regenerate the paper's result figures as PNG")
    p.add_argument("--out", default=".", metavar="DIR", help="folder to write into (default .)")
    p.add_argument(
        "--only", type=int, nargs="+", metavar="N", help="only these figures (3-7, 9, 10, 11)"
    )
    p.set_defaults(func=cmd_figures)
    return parser


def cmd_figures(args: argparse.Namespace) -> int:
    from smcsim.figures import write_figures

    for path in write_figures(args.out, args.only):
        print(f"wrote {path}")
    return 0


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # the same clean-up as Ctrl-C: partial files are removed


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args.func(args))
    except BrokenPipeError:  # the reader went away (smcsim list | head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports it
    except (ValueError, OSError) as err:
        print(f"smcsim: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("smcsim: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
