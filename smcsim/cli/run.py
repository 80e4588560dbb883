"""``smcsim list``, ``run``, ``compare`` and ``figures``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from smcsim import scenarios as sc
from smcsim.cli.common import check_outputs, parse_sets, print_table, read_gains
from smcsim.cli.progress import fraction_callback
from smcsim.cli.report import applicable, format_value, metric_lines, unit_of
from smcsim.cli.trace import Trace
from smcsim.control.controllers import CONTROLLERS, SLIDING_CONTROLLERS
from smcsim.io import atomic_write_json
from smcsim.sim.engine import simulate

__all__ = ["cmd_compare", "cmd_figures", "cmd_list", "cmd_run", "compare_runs"]

# the steady chattering and limit-cycle measures every comparison shows
STEADY_KEYS = ("mean_abs_u_steady", "chatter_power_fraction", "final_error_ptp")
# our reaching laws, compared on the sliding laws they apply to
LAW_VARIANTS = (("smc", "super-twisting"), ("pid-smc", "super-twisting"), ("pid-smc", "discrete"))
TABLE_KEYS = (
    "rise_time_s",
    "settling_time_s",
    "ise",
    "control_tv",
    "control_tv_steady",
    *STEADY_KEYS,
    "max_abs_u",
    "max_abs_cart_position_m",
)
TRACKING_TABLE_KEYS = (
    "rmse",
    "max_abs_error",
    "iae",
    "control_tv_steady",
    *STEADY_KEYS,
    "max_abs_u",
)
SWINGUP_TABLE_KEYS = (
    "swingup_time_s",
    "max_abs_cart_position_m",
    "success",
    "control_tv_steady",
    *STEADY_KEYS,
    "max_abs_u",
)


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
    return config.with_overrides(parse_sets(args.set))


def _print_success_note(config: sc.ScenarioConfig) -> None:
    note = sc.success_note(config)
    if note:
        print(f"note: {note}", file=sys.stderr)


def cmd_run(args: argparse.Namespace) -> int:
    _, controller = sc.resolve_controller(sc.load(args.scenario), args.controller)
    config, controller = sc.resolve_controller(_load(args, [controller]), args.controller)
    sc.check_gains_read([(config, controller)], sc.overrides_of(config))
    check_outputs(args, "json", "rrd")
    with Trace(args, config.scenario.family.view) as trace:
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
    return 0 if status == "ok" else 1


def compare_runs(config: sc.ScenarioConfig) -> list[tuple[str, sc.ScenarioConfig, str]]:
    """``(label, config, controller)`` for each run of ``smcsim compare``.

    A swing-up scenario compares the balance laws used after capture; the others compare
    the four controllers of the paper's Table 2 and the LQR baseline (every library law),
    then our reaching laws on the sliding laws they apply to (:data:`LAW_VARIANTS`,
    labelled ``LAW (REACHING LAW)``). Each law runs with its own reaching law unless
    ``config`` names one.
    """
    own = {"reaching_law": "default", "switching": "default"}
    chosen = config["reaching_law"] != "default" or config["switching"] != "default"
    swingup = config.scenario.default_controller == "swingup"

    def entry(law: str, label: str, overrides: dict) -> tuple[str, sc.ScenarioConfig, str]:
        if swingup:
            run_config = config.with_overrides({"balance_law": law, **overrides})
            return f"swingup+{label}", run_config, "swingup"
        return label, config.with_overrides(overrides) if overrides else config, law

    runs = [entry(law, law, {} if law in SLIDING_CONTROLLERS else own) for law in CONTROLLERS]
    if not chosen:
        runs += [
            entry(law, f"{law} ({reaching})", {"reaching_law": reaching})
            for law, reaching in LAW_VARIANTS
        ]
    return runs


def _table_keys(config: sc.ScenarioConfig) -> tuple[str, ...]:
    if config.scenario.swingup_criteria:
        return SWINGUP_TABLE_KEYS
    if not config.scenario.step_response:
        return TRACKING_TABLE_KEYS
    return TABLE_KEYS


def cmd_compare(args: argparse.Namespace) -> int:
    nominal = sc.load(args.scenario)
    config = _load(args, [controller for _, _, controller in compare_runs(nominal)])
    runs = compare_runs(config)
    sc.check_gains_read([(c, name) for _, c, name in runs], sc.overrides_of(config))
    paper = config.scenario.paper_table or {}
    keys = _table_keys(config)
    check_outputs(args, "json", "rrd")
    rows: dict[str, dict[str, Any]] = {}
    with Trace(args, config.scenario.family.view) as trace:
        last = None
        for label, run_config, controller in runs:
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
        print(f"scenario {config.name}")
        print_table(lines)
        _print_success_note(config)
        if args.json:
            atomic_write_json(
                args.json,
                {"scenario": config.name, "parameters": dict(config.values), "controllers": rows},
            )
            print(f"wrote {args.json}")
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    from smcsim.cli.figures import write_figures

    for path in write_figures(args.out, args.only):
        print(f"wrote {path}")
    return 0
