"""The ``smcsim`` command line: ``list``, ``run`` and ``compare``.

Errors are one line on stderr and exit status 2, never a traceback. Traces go to Rerun
only when asked (``--rrd``, ``--serve``, ``--connect``); nothing ever spawns a viewer.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

from smcsim import scenarios as sc
from smcsim.controllers import CONTROLLERS
from smcsim.engine import simulate
from smcsim.io import atomic_write_json

__all__ = ["main"]

TABLE_KEYS = ("rise_time_s", "settling_time_s", "ise", "control_tv", "max_abs_u")
TRACKING_TABLE_KEYS = ("rmse", "max_abs_error", "iae", "control_tv", "max_abs_u")
SWINGUP_TABLE_KEYS = (
    "swingup_time_s",
    "max_abs_cart_position_m",
    "success",
    "control_tv",
    "max_abs_u",
)


class CliError(Exception):
    """A user error, reported as one line."""


def _parse_sets(pairs: Sequence[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise CliError(f"--set expects key=value, got {pair!r}")
        out[key.strip()] = value.strip()
    return out


def _fmt(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _progress(label: str):
    if not sys.stderr.isatty():
        return None

    def report(fraction: float) -> None:
        end = "" if fraction < 1 else "\n"
        print(f"\r{label}: {fraction:5.0%}", end=end, file=sys.stderr, flush=True)

    return report


class Trace:
    """The Rerun recording of a command, opened before any simulation (errors come first)."""

    def __init__(self, args: argparse.Namespace, plant: str) -> None:
        self.rec = None
        self.url = None
        if not (args.rrd or args.serve or args.connect):
            return
        from smcsim import viz  # rerun is imported only when a trace is asked for

        self.viz = viz
        self.rec, self.url = viz.open_recording(
            rrd=args.rrd, serve=args.serve, connect=args.connect
        )
        self.rec.send_blueprint(viz.blueprint(plant))
        self.args = args
        self.count = 0

    def log(self, setup: sc.Setup, result, label: str) -> None:
        if self.rec is None:
            return
        model = getattr(setup.plant, "model", None)
        self.viz.log_run(self.rec, result, label=label, model=model, color_index=self.count)
        self.count += 1

    def close(self) -> None:
        if self.rec is None:
            return
        self.rec.flush()
        if self.args.rrd:
            print(f"wrote {self.args.rrd} (open it with: rerun {self.args.rrd})")
        if self.args.connect:
            print(f"streamed to the viewer at {self.args.connect}")
        if self.url:
            print(f"serving the Rerun web viewer at {self.url} (Ctrl-C to stop)", flush=True)
            try:
                while True:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                pass
        self.rec.disconnect()


def _run_one(config: sc.ScenarioConfig, controller: str) -> tuple[sc.Setup, Any, dict[str, Any]]:
    setup = sc.build(config, controller)
    result = simulate(
        setup.plant,
        setup.controller,
        x0=setup.x0,
        progress=_progress(f"{config.name} {controller}"),
        **setup.kwargs,
    )
    if result.status[0].value != "ok":
        t_end = result.time[max(int(result.valid_samples[0]) - 1, 0)]
        print(
            f"warning: {controller} run {result.status[0].value} at t = {t_end:.3f} s; "
            "metrics cover the data up to then",
            file=sys.stderr,
        )
    return setup, result, sc.metrics(config, result)


def cmd_list(args: argparse.Namespace) -> int:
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
    if args.params:
        config = sc.load(args.params)
        print(f"parameters of {args.params} (--set key=value):")
        for key, param in sorted(config.scenario.schema().items()):
            print(f"  {key:18s} = {_fmt(config[key]):>10s}  {param.describe()}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    config = sc.load(args.scenario, _parse_sets(args.set))
    controller = args.controller or config.scenario.default_controller
    if controller not in config.scenario.controllers:
        raise CliError(
            f"unknown controller {controller!r} for {config.name}; controllers: "
            f"{', '.join(config.scenario.controllers)}"
        )
    trace = Trace(args, config.scenario.plant)
    setup, result, metrics = _run_one(config, controller)
    status = result.status[0].value
    out_units = result.output_units or "model units"
    ctrl_units = result.control_units or "model units"
    print(f"scenario {config.name}, controller {controller}: status {status}")
    print(f"(output in {out_units}, control in {ctrl_units})")
    width = max(len(k) for k in metrics)
    for key, value in metrics.items():
        print(f"  {key:{width}s}  {_fmt(value)}")
    if args.json:
        atomic_write_json(args.json, {
            "scenario": config.name,
            "controller": controller,
            "parameters": dict(config.values),
            "status": status,
            "units": {"output": result.output_units, "control": result.control_units},
            "metrics": metrics,
        })  # fmt: skip
        print(f"wrote {args.json}")
    trace.log(setup, result, controller)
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


def cmd_compare(args: argparse.Namespace) -> int:
    config = sc.load(args.scenario, _parse_sets(args.set))
    paper = config.scenario.paper_table or {}
    if config.scenario.swingup_criteria:
        keys = SWINGUP_TABLE_KEYS
    elif not config.scenario.step_response:
        keys = TRACKING_TABLE_KEYS
    else:
        keys = TABLE_KEYS
    trace = Trace(args, config.scenario.plant)
    rows: dict[str, dict[str, Any]] = {}
    for label, run_config, controller in compare_runs(config):
        setup, result, metrics = _run_one(run_config, controller)
        rows[label] = {
            "status": result.status[0].value,
            "metrics": metrics,
            "paper": paper.get(label),
        }
        trace.log(setup, result, label)
    header = ["controller", "status", *keys]
    if paper:
        header += ["paper rise_time_s", "paper settling_time_s"]
    lines = [header]
    for label, row in rows.items():
        line = [label, row["status"], *(_fmt(row["metrics"][k]) for k in keys)]
        if paper:
            p = row["paper"] or {}
            line += [_fmt(p.get("rise_time_s")), _fmt(p.get("settling_time_s"))]
        lines.append(line)
    widths = [max(len(str(r[i])) for r in lines) for i in range(len(header))]
    print(f"scenario {config.name}")
    for r in lines:
        print("  " + "  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)))
    if args.json:
        atomic_write_json(
            args.json,
            {"scenario": config.name, "parameters": dict(config.values), "controllers": rows},
        )
        print(f"wrote {args.json}")
    trace.close()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smcsim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list scenarios and controllers")
    p.add_argument("--params", metavar="SCENARIO", help="also list a scenario's parameters")
    p.set_defaults(func=cmd_list)
    for name, func, helptext in (
        ("run", cmd_run, "simulate one scenario with one controller"),
        ("compare", cmd_compare, "all controllers (or balance laws) on one scenario"),
    ):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("scenario")
        if name == "run":
            p.add_argument(
                "--controller", default=None, help="controller name (default: the scenario's own)"
            )
        p.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="KEY=VALUE",
            help="override a scenario parameter (repeatable); see 'smcsim list --params SCENARIO'",
        )
        p.add_argument("--json", metavar="PATH", help="write the results as JSON (atomically)")
        p.add_argument("--rrd", metavar="PATH", help="save the Rerun trace to this .rrd file")
        p.add_argument(
            "--serve",
            action="store_true",
            help="serve a Rerun web viewer on localhost and print its address",
        )
        p.add_argument(
            "--connect",
            nargs="?",
            const="rerun+http://127.0.0.1:9876/proxy",
            default=None,
            metavar="ADDR",
            help="stream to a running Rerun viewer (default address "
            "rerun+http://127.0.0.1:9876/proxy)",
        )
        p.set_defaults(func=func)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (CliError, ValueError, OSError, KeyError) as err:
        msg = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"smcsim: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("smcsim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
