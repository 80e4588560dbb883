"""A robustness study in Rerun: the success map over two axes.

Entity paths: ``study/success_map/CONTROLLER`` (one point per grid cell at its axis
values, red at 0 % to green at 100 %, labelled with the rate) and
``study/success_table/CONTROLLER`` (the rates as a tensor, first axis by second).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

__all__ = ["log_success_map", "rate_colors"]


def rate_colors(rates: np.ndarray) -> np.ndarray:
    """RGB per success rate in [0, 1]: red, through yellow, to green."""
    rates = np.clip(np.asarray(rates, dtype=np.float64), 0.0, 1.0)
    red = np.where(rates < 0.5, 1.0, 2.0 * (1.0 - rates))
    green = np.where(rates < 0.5, 2.0 * rates, 1.0)
    return (np.stack([red, green, np.zeros_like(rates)], axis=1) * 220).astype(np.uint8)


def _coordinate(values: tuple[Any, ...]) -> dict[Any, float]:
    numeric = all(isinstance(v, int | float) for v in values)
    return {v: float(v) if numeric else float(k) for k, v in enumerate(values)}


def log_success_map(rec: rr.RecordingStream, axes, summary: dict[str, Any]) -> None:
    """The success rate of each cell of a two-axis study, per controller."""
    (name_a, values_a), (name_b, values_b) = axes
    pos_a, pos_b = _coordinate(values_a), _coordinate(values_b)
    rec.log(
        "study/axes",
        rr.TextDocument(f"x: {name_b}, y: {name_a}; colour: success rate"),
        static=True,
    )
    for controller, entry in summary.items():
        cells = entry["cells"]
        rates = np.array([c["success_rate"] for c in cells])
        points = np.array([[pos_b[c[name_b]], pos_a[c[name_a]]] for c in cells])
        labels = [f"{100 * r:.0f}%" for r in rates]
        rec.log(
            f"study/success_map/{controller}",
            rr.Points2D(points, colors=rate_colors(rates), labels=labels, radii=0.02),
            static=True,
        )
        table = np.full((len(values_a), len(values_b)), np.nan)
        index_a = {v: k for k, v in enumerate(values_a)}
        index_b = {v: k for k, v in enumerate(values_b)}
        for c, r in zip(cells, rates, strict=True):
            table[index_a[c[name_a]], index_b[c[name_b]]] = r
        rec.log(
            f"study/success_table/{controller}",
            rr.Tensor(table, dim_names=[name_a, name_b]),
            static=True,
        )
