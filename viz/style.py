"""Shared pieces of the Rerun traces: the timeline, entity roots, colours and the scalar
series writer (styling once as static, the samples as one ``send_columns`` column)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from smcsim.result import SimResult

__all__ = ["ENTITY_ROOTS", "GREY", "PALETTE", "TIMELINE", "constant", "series", "shade", "times"]

TIMELINE = "sim_time"
ENTITY_ROOTS = (
    "states",
    "error",
    "sliding",
    "control",
    "disturbance",
    "lyapunov",
    "events",
    "phase",
    "scene",
)
PALETTE = np.array(
    [
        [31, 119, 180],
        [214, 39, 40],
        [44, 160, 44],
        [255, 127, 14],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
    ],
    dtype=np.uint8,
)
GREY = np.array([150, 150, 150], dtype=np.uint8)


def shade(color: np.ndarray, factor: float) -> np.ndarray:
    return np.clip(color.astype(float) * factor + 255 * (1 - factor) * 0.5, 0, 255).astype(np.uint8)


def times(result: SimResult, i: int, mask: np.ndarray | None = None) -> rr.TimeColumn:
    t = result.time[: int(result.valid_samples[i])]
    return rr.TimeColumn(TIMELINE, duration=t if mask is None else t[mask])


def series(
    rec,
    path: str,
    result: SimResult,
    i: int,
    values: np.ndarray,
    *,
    name: str,
    color: np.ndarray,
    width: float = 1.5,
) -> None:
    """A scalar series: styling once as static, the finite samples as one column."""
    nv = int(result.valid_samples[i])
    values = np.asarray(values[:nv], dtype=np.float64)
    finite = np.isfinite(values)
    rec.log(path, rr.SeriesLines(colors=color, names=name, widths=width), static=True)
    if finite.any():
        rec.send_columns(
            path,
            indexes=[times(result, i, finite)],
            columns=rr.Scalars.columns(scalars=values[finite]),
        )


def constant(rec, path: str, result: SimResult, value: float, *, name: str) -> None:
    rec.log(path, rr.SeriesLines(colors=GREY, names=name, widths=1.0), static=True)
    t = np.array([result.time[0], result.time[-1]])
    rec.send_columns(
        path,
        indexes=[rr.TimeColumn(TIMELINE, duration=t)],
        columns=rr.Scalars.columns(scalars=np.full(2, value)),
    )
