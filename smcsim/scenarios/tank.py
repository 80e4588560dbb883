"""The conical tank family (Section VI.2): level in cm, inflow in L/h.

The "true" tank may have another discharge coefficient (``true_discharge``) and a leak
that opens at ``leak_time``; the controller keeps ``discharge``.
"""

from __future__ import annotations

from types import MappingProxyType

from smcsim.plants.tank import TankNominal, TankParams, TankPlant
from smcsim.scenarios.core import (
    Batch,
    Family,
    Scenario,
    Values,
    View,
    disturbance_of,
    per_run,
    register,
    true_value,
)
from smcsim.scenarios.params import Param, gain, lqr_weights, noise, true_param
from smcsim.sim.references import Steps
from smcsim.sim.spec import SimSpec

__all__ = ["TANK", "params"]


def params() -> dict[str, Param]:
    return {
        "level0": Param(20.0, "initial level (cm)", low=0.5, high=70.0, batchable=True),
        "ref_levels": Param("30,35", "set points (cm), comma separated", kind=str),
        "ref_times": Param("0,400", "times the set points start (s), comma separated", kind=str),
        "leak_k": Param(
            5.0, "leak coefficient ((L/h)/sqrt(cm))", low=0.0, high=1e6, batchable=True
        ),
        "leak_time": Param(800.0, "time the leak opens (s)", low=0.0, high=1e9, batchable=True),
        "discharge": Param(
            55.0,
            "controller's model: discharge coefficient ((L/h)/sqrt(cm))",
            low=0.0,
            low_open=True,
        ),
        "true_discharge": true_param(
            "discharge coefficient ((L/h)/sqrt(cm))", "discharge", low=0.0, low_open=True
        ),
        "true_radius": true_param(
            "top radius (cm)", TankParams().radius_cm, low=0.0, low_open=True
        ),
        "true_height": true_param("height (cm)", TankParams().height_cm, low=0.0, low_open=True),
        "noise_level": noise("level (cm)"),
        "pid_kp": gain(20.0, "PID baseline Kp ((L/h)/cm; ours, the paper gives none)", low=0.0),
        "pid_ki": gain(0.5, "PID baseline Ki ((L/h)/(cm s); ours)", low=0.0),
        "pid_kd": gain(0.0, "PID baseline Kd ((L/h) s/cm; ours)", low=0.0),
        **lqr_weights(
            {"lqr_q_int": (1e-4, "int e (1/(cm^2 s^2))"), "lqr_q_e": (1.0, "e (1/cm^2)")},
            100.0,
            "s^2/cm^2",
        ),
    }


def _floats(text: str, key: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{key} must be comma-separated numbers, got {text!r}") from None


def check(v: Values) -> None:
    levels, times = _floats(v["ref_levels"], "ref_levels"), _floats(v["ref_times"], "ref_times")
    if len(levels) != len(times):
        raise ValueError("ref_levels and ref_times must have the same number of entries")
    if any(not 0.5 <= lv <= 70.0 for lv in levels):
        raise ValueError(f"ref_levels must lie in [0.5, 70] cm, got {levels}")
    Steps(times, levels)  # validates the times


def build_spec(v: Values, batch: Batch, n: int, controller: str) -> SimSpec:
    shape = TankParams()
    truth = TankParams(
        radius_cm=true_value(v, batch, "true_radius", shape.radius_cm, n),
        height_cm=true_value(v, batch, "true_height", shape.height_cm, n),
        discharge=true_value(v, batch, "true_discharge", v["discharge"], n),
    )
    leak = {k: per_run(v, batch, k, n) if k in batch else v[k] for k in ("leak_k", "leak_time")}
    return SimSpec(
        plant=TankPlant(truth, leak_k=leak["leak_k"], leak_time_s=leak["leak_time"]),
        nominal=TankNominal(TankParams(discharge=v["discharge"])),
        x0=per_run(v, batch, "level0", n)[:, None],
        duration=v["duration"],
        control_period=v["control_period"],
        physics_step=v["physics_step"],
        reference=Steps(
            _floats(v["ref_times"], "ref_times"), _floats(v["ref_levels"], "ref_levels")
        ),
        disturbance=disturbance_of(v, batch, n),
        control_limits=(0.0, float(truth.inflow_max_lph)),
        meta=MappingProxyType({"segment_ends": _floats(v["ref_times"], "ref_times")[1:]}),
        output_units="cm",
        control_units="L/h",
        input_sign=1.0,
    )


def held_out(config) -> list[dict]:
    """Held-out tuning cases: other starting levels and a discharge coefficient 10 % off."""
    return [
        {"level0": 15.0},
        {"true_discharge": config["discharge"] * 0.9},
        {"level0": 25.0, "true_discharge": config["discharge"] * 1.1},
    ]


TANK = Family(
    "tank",
    params,
    build_spec,
    check,
    MappingProxyType({}),
    noise_keys=("noise_level",),
    held_out=held_out,
    view=View("vessel", "tank"),
)

register(
    Scenario(
        "tank-leak",
        TANK,
        "Level from 20 cm: set point 30 cm, 35 cm from 400 s, a leak 5 sqrt(h) L/h opens at "
        "800 s, 1200 s (set points, leak and duration are ours: the paper gives none); "
        "inflow limited to [0, 400] L/h; paper gains (Ki 4.2), the paper's 0.01 s sampling. "
        "Success (ours): |e| <= 1 cm over the last 100 s of each set point (300-400 s, "
        "1100-1200 s).",
        {"ki": 4.2, "transient": 100.0, "success_tol": 1.0, "success_window": 100.0},
        (1200.0, 0.01, 0.01),
    )
)
