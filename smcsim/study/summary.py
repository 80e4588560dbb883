"""A study's summary: success rates with Wilson intervals, metric quantiles, the worst
samples and, over grid and list axes, a success table per cell."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from smcsim.study.vary import Design

__all__ = ["NON_METRICS", "rank_worst", "summarize", "wilson"]

# row keys that are not metrics
NON_METRICS = frozenset({"sample", "controller", "cell", "status", "success"})
Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _severity(row: dict[str, Any], primary: str) -> tuple[float, float]:
    """Sort key, larger is worse: a failed run first (earlier end worse), then ``primary``."""
    failed = row["status"] != "ok"
    value = row.get(primary)
    if failed:
        return (2.0, -float(row.get("end_time_s") or 0.0))
    if not row["success"]:
        return (1.0, float(value) if value is not None else math.inf)
    return (0.0, float(value) if value is not None else math.inf)


def rank_worst(rows: Sequence[dict[str, Any]], primary: str, k: int) -> list[dict[str, Any]]:
    """The ``k`` worst rows: failed runs, then unsuccessful, by ``primary`` descending."""
    return sorted(rows, key=lambda r: _severity(r, primary), reverse=True)[:k]


def _stats(values: list[float]) -> dict[str, float | None]:
    arr = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if arr.size == 0:
        return {"median": None, "p95": None, "worst": None, "n": 0}
    return {
        "median": float(np.median(arr)),
        "p95": float(np.percentile(arr, 95)),
        "worst": float(arr.max()),
        "n": int(arr.size),
    }


def summarize(
    rows: Sequence[dict[str, Any]],
    design: Design,
    controllers: Sequence[str],
    primary: str,
) -> dict[str, Any]:
    """Per controller: ``success_rate`` (a fraction) and its 95 % Wilson interval, status
    counts, median / p95 / worst of every numeric metric, the worst sample's values and,
    with axes, the success rate of each cell."""
    varied = list(design.values)
    out: dict[str, Any] = {}
    for name in controllers:
        mine = [r for r in rows if r["controller"] == name]
        n = len(mine)
        wins = sum(bool(r["success"]) for r in mine)
        statuses: dict[str, int] = {}
        for r in mine:
            statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        metrics = {}
        for key in mine[0] if mine else ():
            if key in NON_METRICS or key in varied:
                continue
            values = [r[key] for r in mine]
            if all(
                v is None or (isinstance(v, int | float) and not isinstance(v, bool))
                for v in values
            ):
                metrics[key] = _stats(values)
        worst = rank_worst(mine, primary, 1)
        entry: dict[str, Any] = {
            "samples": n,
            "successes": wins,
            "success_rate": wins / n if n else None,
            "success_rate_95ci": list(wilson(wins, n)),
            "statuses": statuses,
            "metrics": metrics,
            "worst_sample": None
            if not worst
            else {
                "sample": worst[0]["sample"],
                "status": worst[0]["status"],
                primary: worst[0].get(primary),
                "values": {k: worst[0][k] for k in varied},
            },
        }
        if design.axes:
            entry["cells"] = _cells(mine, design)
        out[name] = entry
    return out


def _cells(rows: Sequence[dict[str, Any]], design: Design) -> list[dict[str, Any]]:
    by_cell: dict[int, list[bool]] = {}
    for r in rows:
        by_cell.setdefault(r["cell"], []).append(bool(r["success"]))
    table = []
    first = {int(c): int(np.flatnonzero(design.cell == c)[0]) for c in by_cell}
    for cell in sorted(by_cell):
        wins, n = sum(by_cell[cell]), len(by_cell[cell])
        sample = design.sample(first[cell])
        table.append(
            {
                **{name: sample[name] for name, _ in design.axes},
                "samples": n,
                "success_rate": wins / n,
                "success_rate_95ci": list(wilson(wins, n)),
            }
        )
    return table
