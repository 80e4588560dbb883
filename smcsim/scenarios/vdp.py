"""The forced Van der Pol family (Section VI.3): dimensionless state, time in s.

The "true" oscillator may have another stiffness and damping (``true_stiffness``,
``true_damping``); the controller keeps the paper's ``a = 2``, ``mu = 3``.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from smcsim.plants.vdp import VanDerPolNominal, VanDerPolParams, VanDerPolPlant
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
from smcsim.scenarios.params import Param, gain, lqr_weights, noise, state, true_param
from smcsim.sim.references import Sine
from smcsim.sim.spec import SimSpec

__all__ = ["VDP", "params"]


def params() -> dict[str, Param]:
    return {
        "x10": state(math.pi / 60, "initial x1", 100.0),
        "x20": state(0.0, "initial x2", 100.0),
        "ref_amp": Param(0.1, "reference amplitude of y_d = a sin(w t)", low=-100.0, high=100.0),
        "ref_omega": Param(1.0, "reference frequency (rad/s)", low=0.0, low_open=True),
        "true_stiffness": true_param("stiffness a in -a x1", 2.0),
        "true_damping": true_param("damping mu in mu (1 - x1^2) x2", 3.0),
        "true_input_gain": true_param("input gain b in b u", 1.0, low=0.0, low_open=True),
        "u_limit": Param(
            math.inf,
            "actuator limit |u| <= u_limit (inf = none, as in the paper)",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
        "noise_x1": noise("x1"),
        "noise_x2": noise("x2"),
        "pid_kp": gain(100.0, "PID baseline Kp (ours, the paper gives none)", low=0.0),
        "pid_ki": gain(50.0, "PID baseline Ki (ours)", low=0.0),
        "pid_kd": gain(20.0, "PID baseline Kd (ours)", low=0.0),
        **lqr_weights(
            {
                "lqr_q_int": (1e4, "int e (1/s^2)"),
                "lqr_q_e": (1e4, "e"),
                "lqr_q_e_dot": (10.0, "e' (s^2)"),
            },
            1e-3,
            "s^4",
        ),
    }


def build_spec(v: Values, batch: Batch, n: int, controller: str) -> SimSpec:
    nominal = VanDerPolParams()
    limit = float(v["u_limit"])
    truth = VanDerPolParams(
        true_value(v, batch, "true_stiffness", nominal.stiffness, n),
        true_value(v, batch, "true_damping", nominal.damping, n),
        true_value(v, batch, "true_input_gain", nominal.input_gain, n),
    )
    return SimSpec(
        plant=VanDerPolPlant(truth),
        nominal=VanDerPolNominal(nominal),
        x0=np.stack([per_run(v, batch, "x10", n), per_run(v, batch, "x20", n)], axis=1),
        duration=v["duration"],
        control_period=v["control_period"],
        physics_step=v["physics_step"],
        reference=Sine(v["ref_amp"], v["ref_omega"]),
        disturbance=disturbance_of(v, batch, n),
        control_limits=None if math.isinf(limit) else (-limit, limit),
        input_sign=1.0,
    )


def held_out(config) -> list[dict]:
    """Held-out tuning cases: another start, true damping and stiffness off, a weaker
    disturbance."""
    return [
        {"x10": -0.1},
        {"true_damping": 3.5},
        {"true_stiffness": 2.5, "x20": 0.2},
        {"dist_amp": 5.0},
    ]


VDP = Family(
    "vdp",
    params,
    build_spec,
    controllers=MappingProxyType({}),
    noise_keys=("noise_x1", "noise_x2"),
    held_out=held_out,
    view=View("state", "state"),
)

register(
    Scenario(
        "vdp-track",
        VDP,
        "Van der Pol from [pi/60, 0], y_d = 0.1 sin t, d = 10 sin t, paper gains (Ki 8), "
        "0.01 s control period (all the paper's); 20 s, rmse/max error after 2 s (ours). "
        "Success (ours): |e| <= 0.01 (a tenth of the amplitude) over the last 5 s.",
        {
            "ki": 8.0,
            "dist": "sine",
            "dist_amp": 10.0,
            "transient": 2.0,
            "success_tol": 0.01,
            "success_window": 5.0,
        },
        (20.0, 0.01, 0.001),
        step_response=False,
    )
)
