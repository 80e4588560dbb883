"""A study in Rerun: each controller's nominal run beside its worst samples, and over two
grid or list axes a success map."""

from __future__ import annotations

from typing import Any

from smcsim.study.core import sample_run
from smcsim.study.summary import rank_worst

__all__ = ["log_study"]


def log_study(trace, outcome, summary: dict[str, Any], primary: str, worst: int) -> None:
    """Log to ``trace`` (a :class:`smcsim.cli.trace.Trace`)."""
    from smcsim.viz.study import log_success_map

    study, design = outcome.study, outcome.design
    for name in study.controllers:
        setup, result = sample_run(study, design, name, None)
        trace.log(setup, result, f"{name}/nominal")
        mine = [r for r in outcome.rows if r["controller"] == name]
        for row in rank_worst(mine, primary, worst):
            setup, result = sample_run(study, design, name, row["sample"])
            trace.log(setup, result, f"{name}/worst-{row['sample']}")
    if len(design.axes) == 2:
        log_success_map(trace.recording.stream, design.axes, summary)
