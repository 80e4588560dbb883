"""How metrics are shown to a person: units, which metrics apply, and the words for a
missing value. ``smcsim run``, ``compare`` and the commands to come share this.

A metric that applies to the scenario but has no value is ``never`` for a time (the
event did not happen) and ``n/a`` otherwise; a metric that does not apply to the plant
or controller (cart position on the tank, rise time on a sinusoidal reference, reaching
time of a law without a surface) is not printed. JSON keeps every key (``null``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from smcsim.result import SimResult
from smcsim.sim.spec import SimSpec

__all__ = ["METRIC_UNITS", "applicable", "format_value", "unit_of"]

# {y}: output units, {u}: control units
METRIC_UNITS: dict[str, str] = {
    "rise_time_s": "s",
    "settling_time_s": "s",
    "overshoot_pct": "%",
    "steady_state_error": "{y}",
    "ise": "{y}^2 s",
    "iae": "{y} s",
    "itae": "{y} s^2",
    "rmse": "{y}",
    "max_abs_error": "{y}",
    "control_tv": "{u}",
    "control_tv_steady": "{u}",
    "max_abs_u": "{u}",
    "mean_abs_u_steady": "{u}",
    "chatter_power_fraction": "",
    "final_error_ptp": "{y}",
    "final_mean_abs_u": "{u}",
    "saturated_fraction": "",
    "reaching_time_s": "s",
    "lyapunov_decrease_fraction": "",
    "max_abs_cart_position_m": "m",
    "swingup_time_s": "s",
    "max_abs_force_n": "N",
    "force_within_limit": "",
    "slider_limit_hit": "",
    "final_max_abs_theta_rad": "rad",
    "final_max_abs_cart_position_m": "m",
    "final_max_abs_error": "{y}",
    "success": "",
}
TIME_KEYS = frozenset({"rise_time_s", "settling_time_s", "reaching_time_s", "swingup_time_s"})
STEP_KEYS = ("rise_time_s", "settling_time_s", "overshoot_pct")
SURFACE_KEYS = ("reaching_time_s", "lyapunov_decrease_fraction")


def unit_of(key: str, result: SimResult | SimSpec) -> str:
    """The unit of metric ``key`` for this result's (or spec's) plant (``""`` if
    dimensionless)."""
    template = METRIC_UNITS.get(key, "")
    y = result.output_units or "y"
    u = result.control_units or "u"
    if "{y}" in template and not result.output_units:
        template = template.replace(" {y}", "").replace("{y}^2", "").replace("{y}", "")
        template = template.strip()
    if "{u}" in template and not result.control_units:
        return ""
    return template.replace("{y}", y).replace("{u}", u).strip()


def applicable(keys: Any, result: SimResult, *, step_response: bool) -> list[str]:
    """The metric keys that mean something for this plant and controller."""
    drop: set[str] = set()
    if not step_response:
        drop.update(STEP_KEYS)
    if "cart_position_m" not in result.state_names:
        drop.add("max_abs_cart_position_m")
    if not np.isfinite(result.sliding).any():
        drop.update(SURFACE_KEYS)
    if result.control_limits is None or not np.all(np.isfinite(result.control_limits)):
        drop.add("saturated_fraction")
    return [k for k in keys if k not in drop]


def format_value(key: str, value: Any) -> str:
    """A metric value as printed: 4 significant digits, ``never`` / ``n/a`` for none."""
    if value is None:
        return "never" if key in TIME_KEYS else "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def metric_lines(metrics: Mapping[str, Any], result: SimResult, *, step_response: bool):
    """``(key, value text, unit)`` for each applicable metric, in ``metrics`` order."""
    for key in applicable(metrics, result, step_response=step_response):
        value = metrics[key]
        unit = unit_of(key, result) if value is not None and not isinstance(value, bool) else ""
        yield key, format_value(key, value), unit
