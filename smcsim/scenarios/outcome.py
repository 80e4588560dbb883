"""What ``smcsim run`` reports of a scenario's run: the metrics of
:func:`smcsim.compute_metrics` with the scenario's settings, and its success criteria."""

from __future__ import annotations

from typing import Any

import numpy as np

from smcsim.plants.cartpole import wrap_angle
from smcsim.result import SimResult
from smcsim.scenarios.core import ScenarioConfig, check_config
from smcsim.sim.metrics import compute_metrics, swingup_metrics

__all__ = ["check_judged", "final_window", "in_final_window", "scenario_metrics", "success_note"]


def final_window(config: ScenarioConfig) -> tuple[float, float] | None:
    """The run's final success window ``(start, end)`` in s: the last ``success_window``
    s, clipped to the part after ``transient``; ``None`` where nothing is left after it.

    A swing-up's criteria judge the last ``success_window`` s as they are: the swing-up
    is its own transient, timed by ``swingup_time_s``, and a window that still holds it
    rightly fails."""
    end = float(config["duration"])
    start = max(end - float(config["success_window"]), 0.0)
    if not config.scenario.swingup_criteria:
        start = max(start, float(config["transient"]))
    return (start, end) if start < end else None


def in_final_window(config: ScenarioConfig, t: np.ndarray) -> np.ndarray | None:
    """Which sample times ``t`` lie in the final success window (:func:`final_window`),
    ``None`` where there is none."""
    window = final_window(config)
    if window is None:
        return None
    return (t >= window[0] - 1e-9) & (t < window[1] - 1e-9)


def success_note(config: ScenarioConfig) -> str | None:
    """How success is judged where that differs from the scenario's ``success_window``:
    clipped to the part after the transient, or not judged at all (``None``: as set)."""
    window = final_window(config)
    duration, transient = config["duration"], config["transient"]
    if window is None:
        return (
            f"success is not judged: the run (duration {duration:g} s) ends within the "
            f"transient ({transient:g} s); lengthen duration or shorten transient"
        )
    if window[1] - window[0] < config["success_window"] - 1e-9:
        return (
            f"success judged over t in [{window[0]:g}, {window[1]:g}) s: success_window "
            f"{config['success_window']:g} s clipped to the part after the transient "
            f"({transient:g} s)"
        )
    return None


def check_judged(config: ScenarioConfig, what: str) -> None:
    """``ValueError`` for a study or tuning run (``what``) whose runs success cannot
    judge: the final window does not fit after the transient."""
    if final_window(config) is None:
        raise ValueError(f"{what}: {success_note(config)}")


def scenario_metrics(config: ScenarioConfig, result: SimResult, i: int = 0) -> dict[str, Any]:
    """The scenario's metrics of run ``i``, as ``smcsim run`` reports them.

    :func:`smcsim.compute_metrics` with the scenario's ``transient`` and kind of reference,
    plus the swing-up criteria where the scenario has them. Every key is present; one that
    does not apply is ``None``.
    """
    check_config(config)  # compute_metrics checks result and i
    out: dict[str, Any] = compute_metrics(
        result,
        i,
        transient_s=config["transient"],
        step_response=config.scenario.step_response,
        chatter_hz=config["chatter_hz"],
    )
    out.update(_final_activity(config, result, i))
    if config.scenario.swingup_criteria:
        track = result.meta.get("true_track_limit")
        out.update(
            swingup_metrics(
                result,
                i,
                force_limit=config["force_limit"],
                track_limit=config["track_limit"] if track is None else float(track[i]),
                final_window_s=config["success_window"],
                final_angle=config["success_tol"],
            )
        )
    else:
        out.update(_settled(config, result, i))
    return out


def _final_activity(config: ScenarioConfig, result: SimResult, i: int) -> dict[str, Any]:
    """Over the final success window (:func:`final_window`): the peak-to-peak of the
    output about its reference, i.e. of the error (``final_error_ptp``; a swing-up's
    angle wrapped to ``(-pi, pi]``), which shows a limit cycle the success tolerance
    allows, and the mean applied ``|u|`` (``final_mean_abs_u``); ``None`` where the window
    holds no valid sample."""
    out: dict[str, Any] = {"final_error_ptp": None, "final_mean_abs_u": None}
    nv = int(result.valid_samples[i])
    inside = in_final_window(config, result.time[:nv])
    if inside is None or not inside.any():
        return out
    e = result.error[i, :nv][inside]
    if config.scenario.swingup_criteria:
        e = wrap_angle(e)
    out["final_error_ptp"] = float(np.ptp(e))
    out["final_mean_abs_u"] = float(np.mean(np.abs(result.applied[i, :nv][inside])))
    return out


def _settled(config: ScenarioConfig, result: SimResult, i: int) -> dict[str, Any]:
    """``success``: the run is ``ok`` to the end and ``|e| <= success_tol`` over the last
    ``success_window`` s before each set-point change and before the end, each window
    clipped to the part of the run after ``transient`` (a set point that ends within it
    is not judged); ``None`` where the run's final window does not fit
    (:func:`success_note`)."""
    if final_window(config) is None:
        return {"final_max_abs_error": None, "success": None}
    nv = int(result.valid_samples[i])
    ends = [*result.meta.get("segment_ends", ()), result.time[-1] + result.control_period]
    t, err = result.time, np.abs(result.error[i])
    worst = 0.0
    for end in ends:
        start = max(end - config["success_window"], config["transient"])
        window = (t >= start - 1e-9) & (t < end - 1e-9)
        worst = max(worst, float(np.max(err[window], initial=0.0)))
    ok = result.status[i].value == "ok" and nv == t.size and np.isfinite(worst)
    return {
        "final_max_abs_error": worst if ok else None,
        "success": bool(ok and worst <= config["success_tol"]),
    }
