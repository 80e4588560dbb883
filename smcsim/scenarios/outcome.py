"""What ``smcsim run`` reports of a scenario's run: the metrics of
:func:`smcsim.compute_metrics` with the scenario's settings, and its success criteria."""

from __future__ import annotations

from typing import Any

import numpy as np

from smcsim.metrics import compute_metrics, swingup_metrics
from smcsim.result import SimResult
from smcsim.scenarios.core import ScenarioConfig

__all__ = ["scenario_metrics"]


def scenario_metrics(config: ScenarioConfig, result: SimResult, i: int = 0) -> dict[str, Any]:
    """The scenario's metrics of run ``i``, as ``smcsim run`` reports them.

    :func:`smcsim.compute_metrics` with the scenario's ``transient`` and kind of reference,
    plus the swing-up criteria where the scenario has them. Every key is present; one that
    does not apply is ``None``.
    """
    out: dict[str, Any] = compute_metrics(
        result, i, transient_s=config["transient"], step_response=config.scenario.step_response
    )
    if config.scenario.swingup_criteria:
        track = result.meta.get("true_track_limit")
        out.update(
            swingup_metrics(
                result, i, force_limit=config["force_limit"],
                track_limit=config["track_limit"] if track is None else float(track[i]),
                final_window_s=config["success_window"], final_angle=config["success_tol"],
            )
        )  # fmt: skip
    else:
        out.update(_settled(config, result, i))
    return out


def _settled(config: ScenarioConfig, result: SimResult, i: int) -> dict[str, Any]:
    """``success``: the run is ``ok`` to the end and ``|e| <= success_tol`` over the last
    ``success_window`` s before each set-point change and before the end."""
    nv = int(result.valid_samples[i])
    ends = [*result.meta.get("segment_ends", ()), result.time[-1] + result.control_period]
    t, err = result.time, np.abs(result.error[i])
    worst = 0.0
    for end in ends:
        window = (t >= end - config["success_window"] - 1e-9) & (t < end - 1e-9)
        worst = max(worst, float(np.max(err[window], initial=0.0)))
    ok = result.status[i].value == "ok" and nv == t.size and np.isfinite(worst)
    return {
        "final_max_abs_error": worst if ok else None,
        "success": bool(ok and worst <= config["success_tol"]),
    }
