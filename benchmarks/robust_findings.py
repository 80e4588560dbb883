"""The README's robustness findings: success rate of each controller against one varied
true-plant or loop parameter at a time, and the pole mass x delay maps.

Each table row is one grid value (``--samples`` draws per value where noise makes runs
differ); a cell is the success rate in % by the scenario's own criterion (balance: on
the track and |theta| <= 0.05 rad over the last 2 s; swing-up: its criteria; tank: |e|
<= 1 cm over the last 100 s of each set point), with the failure kinds seen.

``--json PATH`` writes the tables for ``benchmarks/render_results.py`` (the docs' tables
come from ``docs/results/robust_findings.json``): one per scenario, a row per parameter
value; and, as ``values``, where each law first fails along each axis.

Usage: ``python benchmarks/robust_findings.py [--figures DIR] [--json PATH]`` (about a
minute on 2 cores).
"""

from __future__ import annotations

import argparse
import time

from smcsim.io import atomic_write_json
from smcsim.scenarios import SCENARIOS
from smcsim.study import Study, run_study, summarize
from smcsim.study.plot import plot_study

LAWS = ("pid-smc", "pid-smc-eq", "smc", "pid")
SWEEPS = {
    "cartpole-balance": (
        ({"dist": "none"}, "true_pole_mass=*0.5:2:7", None),
        ({"dist": "none"}, "delay_periods=0:3:4", None),
        ({"dist": "none"}, "noise_theta=0,1e-4,1e-3,1e-2", 20),
        ({"dist": "none"}, "noise_theta_dot=0,1e-3,1e-2,1e-1", 20),
        ({"dist": "none"}, "true_slider_friction=0,0.5,1,2,4", None),
        ({"dist": "none"}, "true_hinge_friction=0,0.005,0.01,0.02,0.05", None),
        ({}, "true_pole_mass=*0.5:2:7", None),  # the paper's d = 10 sin t
    ),
    "cartpole-swingup": (
        ({}, "true_pole_mass=*0.5:2:13", None),
        ({}, "delay_periods=0:3:4", None),
        ({}, "noise_theta=0,1e-4,1e-3,1e-2", 20),
        ({}, "noise_theta_dot=0,1e-3,1e-2,1e-1", 20),
        ({}, "true_slider_friction=0,0.1,0.25,0.5,1", None),
        ({}, "true_hinge_friction=0,0.001,0.002,0.005,0.01", None),
        ({}, "true_hinge_damping=0,0.0025,0.005,0.01", None),
    ),
    "tank-leak": (
        ({}, "leak_k=0:40:9", None),
        ({}, "true_discharge=*0.6:1.4:9", None),
    ),
}
# overrides and pole-mass axis of each map (the swing-up's fails within +-12.5 %: finer)
MAPS = {
    "cartpole-balance": ({"dist": "none"}, "true_pole_mass=*0.5:2:7"),
    "cartpole-swingup": ({}, "true_pole_mass=*0.8:1.2:9"),
}


def controllers(scenario: str) -> tuple[str, ...]:
    return tuple(f"swingup+{law}" for law in LAWS) if scenario == "cartpole-swingup" else LAWS


def primary(scenario: str) -> str:
    return SCENARIOS[scenario].primary_metric


# how a table names the scenario's own setting where other rows of it change it
DEFAULT_SETTING = {"cartpole-balance": "d = 10 sin t: "}
# how each varied parameter is named in the tables, and how its values are shown
LABELS = {
    "true_pole_mass": ("pole mass", lambda v, nominal: f"{100 * (v / nominal - 1):+.1f} %"),
    "delay_periods": ("control delay (periods)", lambda v, nominal: f"{v:g}"),
    "noise_theta": ("angle noise σ (rad)", lambda v, nominal: f"{v:g}"),
    "noise_theta_dot": ("rate noise σ (rad/s)", lambda v, nominal: f"{v:g}"),
    "true_slider_friction": ("slider friction (N)", lambda v, nominal: f"{v:g}"),
    "true_hinge_friction": ("hinge friction (N m)", lambda v, nominal: f"{v:g}"),
    "true_hinge_damping": ("hinge damping (N m s/rad)", lambda v, nominal: f"{v:g}"),
    "leak_k": ("leak k ((L/h)/√cm)", lambda v, nominal: f"{v:g}"),
    "true_discharge": (
        "discharge coefficient",
        lambda v, nominal: f"{100 * (v / nominal - 1):+.0f} %",
    ),
}


def slug(text: str) -> str:
    """A value key's part: lower case, words joined by ``-``."""
    return "-".join("".join(c if c.isalnum() else " " for c in text.lower()).split())


def thresholds(key: str, points: list, nominal: float, values: dict) -> None:
    """Where a law stops succeeding along one axis, either side of the nominal value:
    ``KEY.fails_above`` (the first value above it where a run fails), ``KEY.holds_to``
    (the last one before that) and ``KEY.fails_below``; ``none`` where it never fails.
    ``points``: ``(value, shown, success_rate)`` in grid order, ``nominal`` among them or
    not."""
    above = [p for p in points if p[0] > nominal]
    below = [p for p in reversed(points) if p[0] < nominal]
    first = next((p for p in above if p[2] < 1.0), None)
    values[f"{key}.fails_above"] = first[1] if first else "none"
    held = [p for p in above if first is None or p[0] < first[0]]
    values[f"{key}.holds_to"] = held[-1][1] if held else "none"
    low = next((p for p in below if p[2] < 1.0), None)
    values[f"{key}.fails_below"] = low[1] if low else "none"


def sweep(
    scenario: str, overrides: dict, vary: str, samples: int | None, values: dict
) -> list[list[str]]:
    """Print one sweep's table; its rows ``[setting, parameter, value, rates...]``. Each
    law's thresholds along the axis go into ``values`` (:func:`thresholds`)."""
    names = controllers(scenario)
    study = Study(scenario, overrides, names, (vary,), samples, seed=0)
    out = run_study(study)
    summary = summarize(out.rows, out.design, names, primary(scenario))
    axis = vary.split("=")[0]
    setting = ", ".join(f"{k}={v}" for k, v in overrides.items()) or "defaults"
    print(
        f"\n{scenario} ({setting}): success % against {axis} "
        f"({out.design.size} samples, {out.wall_s:.0f} s)"
    )
    print("| " + axis + " | " + " | ".join(n.removeprefix("swingup+") for n in names) + " |")
    print("|---" * (len(names) + 1) + "|")
    label, shown = LABELS[axis]
    config = study.config()
    param = config.scenario.schema()[axis]
    nominal = param.model_value(config.values)
    nominal = float(config[axis]) if nominal is None else nominal
    table = []
    for k, cell in enumerate(summary[names[0]]["cells"]):
        rates = []
        for n in names:
            c = summary[n]["cells"][k]
            mine = [r for r in out.rows if r["controller"] == n and r["cell"] == k]
            kinds = sorted({r["status"] for r in mine if not r["success"]} - {"ok"})
            rates.append(
                f"{100 * c['success_rate']:.0f}" + (f" ({', '.join(kinds)})" if kinds else "")
            )
        print(f"| {cell[axis]:g} | " + " | ".join(rates) + " |")
        extra = f"{setting}: " if setting != "defaults" else DEFAULT_SETTING.get(scenario, "")
        table.append([f"{extra}{label}", shown(cell[axis], nominal), *rates])
    for n in names:
        cells = summary[n]["cells"]
        points = [(c[axis], table[k][1], c["success_rate"]) for k, c in enumerate(cells)]
        key = f"{scenario}.{n.removeprefix('swingup+')}.{slug(table[0][0])}"
        thresholds(key, points, nominal, values)
    return table


def grid_map(scenario: str, figures: str | None) -> None:
    names = controllers(scenario)
    overrides, mass = MAPS[scenario]
    study = Study(scenario, overrides, names, (mass, "delay_periods=0:3:4"), None, seed=0)
    out = run_study(study)
    summary = summarize(out.rows, out.design, names, primary(scenario))
    print(
        f"\n{scenario}: pole mass x delay map, {out.design.size} samples per controller, "
        f"{out.wall_s:.0f} s"
    )
    for n in names:
        ok = [c for c in summary[n]["cells"] if c["success_rate"] == 1.0]
        print(f"  {n}: {len(ok)} of {len(summary[n]['cells'])} cells succeed")
    if figures:
        path = f"{figures}/robust_{scenario.removeprefix('cartpole-')}.png"
        plot_study(path, out, summary)
        print(f"  wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figures", metavar="DIR", help="write the two maps as PNG here")
    ap.add_argument("--json", metavar="PATH", help="write the tables for the docs")
    args = ap.parse_args()
    start = time.perf_counter()
    tables, values = {}, {}
    for scenario, sweeps in SWEEPS.items():
        rows = []
        for overrides, vary, samples in sweeps:
            rows += sweep(scenario, overrides, vary, samples, values)
        laws = [n.removeprefix("swingup+") for n in controllers(scenario)]
        tables[scenario] = {"columns": ["varied", "value", *laws], "rows": rows}
    for scenario in MAPS:
        grid_map(scenario, args.figures)
    print(f"\ntotal {time.perf_counter() - start:.0f} s")
    if args.json:
        command = "python benchmarks/robust_findings.py --figures docs/figures --json "
        atomic_write_json(
            args.json,
            {
                "command": command + "docs/results/robust_findings.json",
                "tables": tables,
                "values": values,
            },
        )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
