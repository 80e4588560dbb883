"""Log :class:`smcsim.SimResult` traces to Rerun (see the package docstring for entity
paths): :func:`log_run` composes the series (:mod:`.series`) and the scene (:mod:`.scenes`)."""

from __future__ import annotations

import mujoco
import rerun as rr

from smcsim.result import SimResult
from smcsim.viz.blueprint import blueprint
from smcsim.viz.scenes import log_scene
from smcsim.viz.series import (
    log_controls,
    log_events,
    log_lyapunov,
    log_phase_portrait,
    log_sliding,
    log_states,
    lyapunov,
)
from smcsim.viz.style import ENTITY_ROOTS, PALETTE, TIMELINE

__all__ = [
    "ENTITY_ROOTS",
    "TIMELINE",
    "blueprint",
    "log_controls",
    "log_events",
    "log_lyapunov",
    "log_phase_portrait",
    "log_run",
    "log_scene",
    "log_sliding",
    "log_states",
    "lyapunov",
]


def log_run(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str | None = None,
    model: mujoco.MjModel | None = None,
    color_index: int = 0,
) -> None:
    """Everything about run ``i`` of ``result`` under ``LABEL`` (default: its controller)."""
    label = label or str(result.meta.get("controller", "run"))
    color = PALETTE[color_index % len(PALETTE)]
    log_states(rec, result, i, label=label, color=color)
    log_sliding(rec, result, i, label=label, color=color)
    log_controls(rec, result, i, label=label, color=color)
    log_lyapunov(rec, result, i, label=label, color=color)
    log_events(rec, result, i, label=label)
    log_phase_portrait(rec, result, i, label=label, color=color)
    log_scene(rec, result, i, label=label, model=model, color=color)
