"""The comparison tables of the docs: the paper's Table 2 and the other scenarios.

Each table is what ``smcsim compare SCENARIO`` measures (the same runs, through
``smcsim.cli.run.compare_runs``), with the variants the docs discuss run beside it:

- ``table2``: ``cartpole-balance`` as the README's headline, with the paper's figures;
- ``table2-variants``: the same four laws without the disturbance (``dist=none``), at a
  1 ms control period, and started on the sliding surface
  (``cartpole-balance-surface``, at 10 ms and 1 ms);
- ``others``: ``vdp-track``, ``tank-leak`` (pid-smc also with ``anti_windup=off``, the
  paper's law) and the outcome of ``cartpole-impulse``;
- ``tank-windup``: what the tank's anti-windup changes for each law;
- ``swingup-laws``: ``cartpole-swingup`` with each balance law after capture.

``--json PATH`` writes them for ``benchmarks/render_results.py``
(``docs/results/compare_tables.json``).

Usage: ``python benchmarks/compare_tables.py [--json PATH]`` (about two minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import math
import re
import time
from itertools import pairwise
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim.cli.report import format_value
from smcsim.cli.run import compare_runs
from smcsim.io import atomic_write_json
from smcsim.sim.engine import simulate

COMMAND = "python benchmarks/compare_tables.py --json docs/results/compare_tables.json"


def run(name: str, overrides: dict[str, Any] | None = None) -> dict[str, tuple[Any, dict]]:
    """``{label: (result, metrics)}`` of ``smcsim compare NAME --set overrides`` (each run
    once: the tables and the values share them)."""
    key = (name, tuple(sorted((overrides or {}).items())))
    if key not in _RUNS:
        _RUNS[key] = _compare(name, overrides)
    return _RUNS[key]


_RUNS: dict[tuple, dict[str, tuple[Any, dict]]] = {}


def _compare(name: str, overrides: dict[str, Any] | None) -> dict[str, tuple[Any, dict]]:
    config = sc.load(name).with_overrides(overrides or {})
    out = {}
    for label, run_config, controller in compare_runs(config):
        setup = sc.build(run_config, controller)
        result = simulate(setup.spec, setup.controller)
        out[label] = (result, sc.scenario_metrics(run_config, result))
    return out


def cell(key: str, metrics: dict, bold: bool = False) -> str:
    text = format_value(key, metrics[key])
    return f"**{text}**" if bold else text


def table2() -> dict:
    runs = run("cartpole-balance")
    paper = sc.load("cartpole-balance").scenario.paper_table or {}
    best = min(runs, key=lambda label: runs[label][1]["ise"])
    rows = []
    for label, (_, m) in runs.items():
        p = paper.get(label)
        quoted = "–"
        if p:
            quoted = f"{p['rise_time_s']:g} / {p['settling_time_s']:g}"
        win = label == best
        rows.append(
            [
                label,
                cell("rise_time_s", m, win),
                cell("settling_time_s", m, win),
                cell("ise", m, win),
                cell("control_tv_steady", m),
                cell("max_abs_u", m),
                cell("max_abs_cart_position_m", m),
                quoted,
            ]
        )
    columns = [
        "controller",
        "rise (s)",
        "2 % settling (s)",
        "ISE (rad² s)",
        "control TV after 1 s (N)",
        "max \\|u\\| (N)",
        "cart travel (m)",
        "paper rise / settling (s)",
    ]
    return {"columns": columns, "rows": rows}


def table2_variants() -> dict:
    cases = (
        ("as in Table 2", "cartpole-balance", {}),
        ("no disturbance (`--set dist=none`)", "cartpole-balance", {"dist": "none"}),
        ("1 ms control period", "cartpole-balance", {"control_period": 0.001}),
        ("started on the surface (`cartpole-balance-surface`)", "cartpole-balance-surface", {}),
        (
            "on the surface, 1 ms control period",
            "cartpole-balance-surface",
            {"control_period": 0.001},
        ),
    )
    rows = []
    for text, name, overrides in cases:
        for label, (_, m) in run(name, overrides).items():
            rows.append(
                [
                    text if label == "pid" else "",
                    label,
                    cell("rise_time_s", m),
                    cell("settling_time_s", m),
                    cell("control_tv", m),
                    cell("control_tv_steady", m),
                ]
            )
    columns = [
        "variant",
        "controller",
        "rise (s)",
        "2 % settling (s)",
        "control TV (N)",
        "control TV after 1 s (N)",
    ]
    return {"columns": columns, "rows": rows}


def impulse_outcome(result, metrics: dict) -> str:
    """What a kicked pole does: diverges, recovers, or turns over and balances again."""
    n = int(result.valid_samples[0])
    theta = result.output[0, :n]
    if result.status[0].value != "ok":
        return f"diverged at {result.time[n - 1]:.3g} s"
    turns = round(theta[-1] / (2 * math.pi))
    end = f"θ = {theta[-1]:.3g} rad at {result.time[n - 1]:.3g} s"
    if abs(theta[-1] - 2 * math.pi * turns) > 0.1:  # not upright at the end
        return f"pole spins ({end})"
    if turns:
        return f"turned over {abs(turns)} time(s), upright again near {turns} × 2π ({end})"
    return (
        f"recovered (max \\|θ\\| {np.max(np.abs(theta)):.3g} rad, "
        f"max \\|u\\| {metrics['max_abs_u']:.3g} N)"
    )


def others() -> dict:
    vdp = run("vdp-track")
    tank = run("tank-leak")
    paper_tank = run("tank-leak", {"anti_windup": "off"})
    impulse = run("cartpole-impulse")
    laws = list(vdp)  # every law compare runs, our reaching laws included

    def metric_row(title: str, runs: dict, key: str, paper_runs: dict | None = None) -> list:
        row = [title]
        best = min(laws, key=lambda law: runs[law][1][key] or math.inf)
        for law in laws:
            text = cell(key, runs[law][1], law == best and key in ("rmse", "ise"))
            if paper_runs is not None and law == "pid-smc":
                text += f" ({format_value(key, paper_runs[law][1][key])} with `anti_windup=off`)"
            row.append(text)
        return row

    rows = [
        metric_row("`vdp-track` RMSE after 2 s", vdp, "rmse"),
        metric_row("`vdp-track` max \\|u\\|", vdp, "max_abs_u"),
        metric_row("`vdp-track` control TV after 2 s", vdp, "control_tv_steady"),
        metric_row("`vdp-track` mean \\|u\\| after 2 s", vdp, "mean_abs_u_steady"),
        metric_row("`tank-leak` ISE (cm² s)", tank, "ise", paper_tank),
        metric_row("`tank-leak` 2 % settling (s)", tank, "settling_time_s", paper_tank),
        metric_row("`tank-leak` control TV after 100 s (L/h)", tank, "control_tv_steady"),
        ["`cartpole-impulse` outcome", *(impulse_outcome(*impulse[law]) for law in laws)],
    ]
    return {"columns": ["scenario", *laws], "rows": rows}


def tank_windup() -> dict:
    rows = []
    for setting in ("on", "off"):
        runs = run("tank-leak", {"anti_windup": setting})
        for law, (result, m) in runs.items():
            level = result.output[0]
            step = np.flatnonzero(np.diff(result.reference[0]))
            first = slice(0, step[0] + 1 if step.size else level.size)
            overshoot = np.max(level[first] - result.reference[0, 0])
            rows.append(
                [
                    f"`anti_windup={setting}`" if law == "pid" else "",
                    law,
                    cell("ise", m),
                    cell("settling_time_s", m),
                    f"{max(overshoot, 0.0):.3g}",
                    cell("control_tv", m),
                ]
            )
    columns = [
        "setting",
        "controller",
        "ISE (cm² s)",
        "2 % settling (s)",
        "overshoot of the first set point (cm)",
        "control TV (L/h)",
    ]
    return {"columns": columns, "rows": rows}


def swingup_laws() -> dict:
    rows = []
    for label, (_, m) in run("cartpole-swingup").items():
        rows.append(
            [
                label,
                cell("success", m),
                cell("swingup_time_s", m),
                f"{m['final_max_abs_theta_rad']:.3g}",
                f"{m['final_max_abs_cart_position_m']:.3g}",
            ]
        )
    columns = [
        "controller",
        "success",
        "swing-up time (s)",
        "max \\|θ\\| over the last 2 s (rad)",
        "max \\|x\\| over the last 2 s (m)",
    ]
    return {"columns": columns, "rows": rows}


def sci(x: float, digits: int) -> str:
    """``x`` to ``digits`` significant digits, an exponent written ``4.1e4``."""
    text = f"{x:.{digits}g}"
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m[1] == "-" else "") + m[2], text)


def _overshoots(result) -> list[float]:
    """How far the level passes each set point (cm), one per set point."""
    level, ref = result.output[0], result.reference[0]
    edges = [0, *(np.flatnonzero(np.diff(ref)) + 1), ref.size]
    return [float(max(np.max(level[a:b] - ref[a]), 0.0)) for a, b in pairwise(edges)]


def values() -> dict[str, str]:
    """The figures docs/paper.md quotes, from the same runs as the tables (and two more:
    the balance law from hanging, and Table 2's run measured after 0.2 s)."""
    out = {}
    balance = run("cartpole-balance")
    for law, (_, m) in balance.items():
        out[f"table2.{law}.cart_travel_m"] = f"{sci(m['max_abs_cart_position_m'], 3)} m"
        out[f"table2.{law}.settling_s"] = format_value("settling_time_s", m["settling_time_s"])
    m = balance["pid-smc"][1]
    out["table2.pid-smc.control_tv_n"] = f"{m['control_tv']:.0f} N"
    out["table2.pid-smc.control_tv_steady_n"] = f"{m['control_tv_steady']:.0f} N"
    smc = balance["smc"][0]
    out["table2.smc.final_theta_rad"] = f"{sci(smc.output[0, -1], 3)} rad"
    out["table2.pid-smc-eq.final_theta_rad"] = (
        f"{sci(balance['pid-smc-eq'][0].output[0, -1], 2)} rad"
    )
    late = run("cartpole-balance", {"transient": 0.2})["pid-smc"][1]
    out["table2.pid-smc.rmse_after_0.2_s"] = f"{sci(late['rmse'], 2)} rad"
    out["table2.pid-smc.max_error_after_0.2_s"] = f"{sci(late['max_abs_error'], 2)} rad"
    hanging = run("cartpole-balance", {"theta0": 3.14159})["pid-smc"][1]
    out["hanging.pid-smc.settling_s"] = format_value("settling_time_s", hanging["settling_time_s"])
    out["hanging.pid-smc.max_u_n"] = f"{sci(hanging['max_abs_u'], 2)} N"
    out["hanging.pid-smc.cart_travel_km"] = f"{sci(hanging['max_abs_cart_position_m'] / 1e3, 2)} km"
    vdp = run("vdp-track")
    out["vdp.pid-smc.rmse"] = f"{sci(vdp['pid-smc'][1]['rmse'], 2)}"
    out["vdp.pid-smc.max_u"] = f"{sci(vdp['pid-smc'][1]['max_abs_u'], 3)}"
    out["vdp.pid-smc-eq.rmse"] = f"{sci(vdp['pid-smc-eq'][1]['rmse'], 2)}"
    for setting in ("on", "off"):
        tank = run("tank-leak", {"anti_windup": setting})["pid-smc"]
        shoots = _overshoots(tank[0])  # the steps to 30 cm and to 35 cm
        out[f"tank.anti_windup_{setting}.overshoots_cm"] = " and ".join(
            f"{sci(x, 2)}" for x in shoots
        )
        out[f"tank.anti_windup_{setting}.ise"] = f"{tank[1]['ise']:.0f} cm² s"
    impulse = run("cartpole-impulse")["pid-smc"]
    theta = impulse[0].output[0, : int(impulse[0].valid_samples[0])]
    out["impulse.pid-smc.peak_rad"] = f"{sci(np.max(np.abs(theta)), 2)} rad"
    out["impulse.pid-smc.max_u_n"] = f"{sci(impulse[1]['max_abs_u'], 1)} N"
    return out


TABLES = {
    "table2": table2,
    "table2-variants": table2_variants,
    "others": others,
    "tank-windup": tank_windup,
    "swingup-laws": swingup_laws,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="PATH", help="write the tables for the docs")
    args = parser.parse_args()
    tables = {}
    for name, make in TABLES.items():
        t0 = time.perf_counter()
        tables[name] = make()
        print(f"{name} ({time.perf_counter() - t0:.1f} s)")
        print(" | ".join(tables[name]["columns"]))
        for row in tables[name]["rows"]:
            print(" | ".join(row))
    figures = values()
    for key, value in figures.items():
        print(f"{key}: {value}")
    if args.json:
        atomic_write_json(args.json, {"command": COMMAND, "tables": tables, "values": figures})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
