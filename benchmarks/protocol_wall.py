"""The benchmark's full protocol as it ran: per task, the wall time of its run and of its
units, read from the reports ``smcsim benchmark TASK --json`` wrote (the docs' tables,
``docs/results/benchmark-TASK.json``), and the four tasks together.

A report whose budget is not the full protocol (``smcsim.tuning.benchmark.Budget()``) is
refused: its wall time is not the protocol's.

``--json PATH`` writes the figures for ``benchmarks/render_results.py``
(``docs/results/protocol_wall.json``).

Usage: ``python benchmarks/protocol_wall.py [--results DIR] [--json PATH]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from smcsim.io import atomic_write_json
from smcsim.tuning import benchmark as bm

COMMAND = "python benchmarks/protocol_wall.py --json docs/results/protocol_wall.json"
COLUMNS = ["task", "units", "the run's wall time", "its units' wall time", "backend"]


def _full(budget: dict) -> bool:
    full = dataclasses.asdict(bm.Budget())
    return all(budget.get(k) == (list(v) if isinstance(v, tuple) else v) for k, v in full.items())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", default="docs/results", help="where the reports are")
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    rows, values = [], {}
    total = 0.0
    for task in bm.TASKS:
        path = Path(args.results) / f"benchmark-{task}.json"
        try:
            report = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            sys.exit(f"protocol_wall: {path}: {exc}")
        if not _full(report["budget"]):
            sys.exit(f"protocol_wall: {path} is not the full protocol: {report['budget']}")
        wall = float(report["wall_time_s"])
        total += wall
        rows.append(
            [
                task,
                str(len(report["results"])),
                f"{wall / 60:.1f} min",
                f"{float(report['units_total_wall_s']) / 60:.1f} min",
                str(report["backend"]),
            ]
        )
        values[f"protocol.{task}.min"] = f"{wall / 60:.1f}"
    rows.append(["all", "", f"{total / 60:.1f} min", "", ""])
    values["protocol.total_min"] = f"{total / 60:.1f}"
    for row in rows:
        print("  ".join(f"{c:>22s}" for c in row))
    if args.json:
        atomic_write_json(
            args.json,
            {
                "command": COMMAND,
                "tables": {"protocol": {"columns": COLUMNS, "rows": rows}},
                "values": values,
            },
        )


if __name__ == "__main__":
    main()
