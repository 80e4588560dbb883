"""A tuning run in Rerun: cost curves per iteration and the swarm over the iterations.

Entity paths: ``tuning/cost/{best,mean}`` (scalars on the ``iteration`` timeline),
``tuning/holdout/success`` (the best gains' held-out success rate where judged) and
``tuning/swarm`` (the population as points in the first two or three tuned parameters,
log10 where searched on a log scale; ``tuning/swarm_axes`` names them).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

from smcsim.viz.style import PALETTE

__all__ = ["ITERATION", "log_tuning"]

ITERATION = "iteration"


def log_tuning(rec: rr.RecordingStream, report: dict[str, Any], result, space) -> None:
    """Cost curves and swarm positions of a tuning run (``result`` from the optimiser)."""
    history = report["history"]
    for name, color in (("best", PALETTE[0]), ("mean", PALETTE[1])):
        values = np.array([h[name] for h in history], dtype=np.float64)
        values = np.where(values < report["penalty"], values, np.nan)  # penalties flatten it
        rec.log(f"tuning/cost/{name}", rr.SeriesLines(colors=color, names=name), static=True)
        finite = np.isfinite(values)
        if finite.any():
            rec.send_columns(
                f"tuning/cost/{name}",
                indexes=[rr.TimeColumn(ITERATION, sequence=np.flatnonzero(finite))],
                columns=rr.Scalars.columns(scalars=values[finite]),
            )
    judged = [(h["iteration"], h["holdout_success"]) for h in history if "holdout_success" in h]
    if judged:
        rec.log(
            "tuning/holdout/success",
            rr.SeriesLines(colors=PALETTE[3], names="held-out success"),
            static=True,
        )
        rec.send_columns(
            "tuning/holdout/success",
            indexes=[rr.TimeColumn(ITERATION, sequence=[k for k, _ in judged])],
            columns=rr.Scalars.columns(scalars=np.array([v for _, v in judged], dtype=float)),
        )
    if not result.positions:
        return
    d = min(3, len(space.names))
    axes = [f"log10 {n}" if space.log[j] else n for j, n in enumerate(space.names[:d])]
    rec.log("tuning/swarm_axes", rr.TextDocument(", ".join(axes)), static=True)
    counts = [p.shape[0] for p in result.positions]
    points = np.concatenate([p[:, :d] for p in result.positions])
    if d == 1:
        points = np.concatenate([points, np.zeros_like(points)], axis=1)
    cls = rr.Points3D if d == 3 else rr.Points2D
    rec.log("tuning/swarm", cls.from_fields(colors=PALETTE[2], radii=0.01), static=True)
    rec.send_columns(
        "tuning/swarm",
        indexes=[rr.TimeColumn(ITERATION, sequence=np.arange(len(counts)))],
        columns=cls.columns(positions=points).partition(counts),
    )
