"""Scenario parameters: one :class:`Param` per key, with its default, unit, range and meaning.

The parameters every scenario has (times, gains, reaching law, disturbance) are here;
each plant family adds its own table (:mod:`smcsim.scenarios.cartpole` and siblings).
Values are checked with the package's one range check, :func:`smcsim._validate.check_range`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from smcsim._validate import check_range, interval, out_of_range
from smcsim.control.controllers import DEFAULT_GAINS, SWITCHINGS
from smcsim.control.laws import REACHING_LAWS

__all__ = ["GAIN_MAX", "Param", "common_params", "gain", "noise", "state", "true_param"]

GAIN_MAX = 1e6  # no gain of these laws is meaningful beyond this


@dataclass(frozen=True)
class Param:
    """One scenario parameter: default, type, allowed range or choices, and meaning.

    Numbers must be finite unless ``allow_inf`` (a limit, ``inf`` meaning none); ``nan``
    is accepted only where ``allow_nan`` (a "true" plant parameter, ``nan`` meaning the
    controller model's value). ``batchable`` parameters may take one value per run.
    """

    default: Any
    doc: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] | None = None
    kind: type = float
    batchable: bool = False
    allow_inf: bool = False
    allow_nan: bool = False
    nominal: str | float | None = None  # a true_* key's model value: a key, or a number

    def model_value(self, values: Any) -> float | None:
        """A ``true_*`` parameter's model value among ``values`` (``None`` for another)."""
        if isinstance(self.nominal, str):
            return float(values[self.nominal])
        return None if self.nominal is None else float(self.nominal)

    def parse(self, key: str, raw: Any) -> Any:
        """``raw`` (a string from ``--set`` or a value) as this parameter's type, checked."""
        if self.choices is not None:
            value = str(raw)
            if value not in self.choices:
                raise ValueError(f"{key} must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        if self.kind is str:
            return str(raw)
        try:
            value = self.kind(raw)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"{key} must be a {self.kind.__name__}, got {raw!r}") from None
        self.check(key, np.asarray(value, dtype=float))
        return value

    def check(self, key: str, arr: np.ndarray) -> None:
        if self.kind is int and np.any(np.asarray(arr) != np.round(arr)):
            raise ValueError(f"{key} must be a whole number, got {arr!r}")
        check_range(
            arr,
            key,
            low=self.low,
            high=self.high,
            low_open=self.low_open,
            high_open=self.high_open,
            allow_nan=self.allow_nan,
            allow_inf=self.allow_inf,
        )

    def admits(self, values: np.ndarray) -> np.ndarray:
        """Elementwise: which finite ``values`` this parameter accepts (NaN: never)."""
        values = np.asarray(values, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            bad = out_of_range(
                values,
                low=self.low,
                high=self.high,
                low_open=self.low_open,
                high_open=self.high_open,
                allow_inf=self.allow_inf,
            )
        return ~bad & ~np.isnan(values)

    def interval(self) -> str:
        return interval(
            self.low,
            self.high,
            low_open=self.low_open,
            high_open=self.high_open,
            allow_inf=self.allow_inf,
        )

    def describe(self) -> str:
        if self.choices:
            allowed = "|".join(self.choices)
        elif self.low is None and self.high is None and not self.allow_inf:
            allowed = f"any finite {self.kind.__name__}"
        else:
            allowed = self.interval()
        if self.allow_nan:
            allowed += ", or nan"
        return f"{self.doc}; allowed: {allowed}"


def gain(default: float, doc: str, **kw: Any) -> Param:
    """A per-run (batchable) gain, at most :data:`GAIN_MAX` unless ``high`` says otherwise."""
    return Param(default, doc, batchable=True, **{"high": GAIN_MAX, **kw})


def state(default: float, doc: str, bound: float) -> Param:
    """An initial-state value, per run, within ``[-bound, bound]``."""
    return Param(default, doc, low=-bound, high=bound, batchable=True)


def true_param(doc: str, nominal: str | float, **kw: Any) -> Param:
    """A "true" plant parameter, per run; ``nan`` (the default) means the model's value,
    ``nominal``: the key that holds it, or the number."""
    return gain(
        math.nan, f"plant's {doc}; nan = the model's", allow_nan=True, nominal=nominal, **kw
    )


def lqr_weights(weights: dict[str, tuple[float, str]], effort: float, units: str) -> dict:
    """The ``lqr`` controller's weights (ours): ``{key: (default, what it weighs)}`` on the
    state and ``lqr_r`` on the command (``units``); per run like the other gains (each run
    then solves its own Riccati equation)."""
    out = {
        key: gain(value, f"lqr: weight on {what} (ours)", low=0.0)
        for key, (value, what) in weights.items()
    }
    out["lqr_r"] = gain(
        effort, f"lqr: weight on the command squared ({units}; ours)", low=0.0, low_open=True
    )
    return out


def noise(state_doc: str) -> Param:
    """Sensor noise std on one measured state, per run (units of that state)."""
    return Param(
        0.0, f"sensor noise std on the measured {state_doc}", low=0.0, high=1e6, batchable=True
    )


def common_params(duration: float, control_period: float, physics_step: float) -> dict[str, Param]:
    """The parameters of every scenario; the gains default to the paper's cart-pole gains
    (ours where the paper gives none: ``smcsim.control.controllers.OUR_GAINS``)."""
    g = DEFAULT_GAINS
    return {
        "duration": Param(duration, "simulated time (s)", low=0.0, low_open=True),
        "control_period": Param(
            control_period, "control period, zero-order hold (s)", low=0.0, low_open=True
        ),
        "physics_step": Param(physics_step, "integration step (s)", low=1e-5),
        "transient": Param(1.0, "time after which rmse and max_abs_error are taken (s)", low=0.0),
        "chatter_hz": Param(
            2.0,
            "chatter_power_fraction: the command's power above this frequency (Hz; ours)",
            low=0.0,
            low_open=True,
        ),
        "kp": gain(g["kp"], "surface gain Kp", low=0.0, low_open=True),
        "ki": gain(g["ki"], "surface gain Ki", low=0.0),
        "kd": gain(g["kd"], "surface gain Kd (unused for the tank)", low=0.0, low_open=True),
        "k": gain(g["k"], "reaching-law linear gain k (1/s)", low=0.0),
        "ksc": gain(g["ksc"], "switching gain ksc", low=0.0),
        "alpha": gain(
            g["alpha"], "power-rate exponent alpha (ours: the paper gives none)", low=0.0, high=2.0
        ),
        "phi": gain(
            g["phi"],
            "boundary-layer width phi (units of s; ours: the paper gives none)",
            low=0.0,
            low_open=True,
        ),
        "lam": gain(g["lam"], "1-SMC surface slope lambda (1/s; ours)", low=0.0, low_open=True),
        "st_k1": gain(g["st_k1"], "super-twisting: gain k1 on |s|^(1/2) sgn(s) (ours)", low=0.0),
        "st_k2": gain(g["st_k2"], "super-twisting: gain k2 of v' = -k2 sgn(s) (ours)", low=0.0),
        "gao_qt": gain(
            g["gao_qt"],
            "discrete reaching law: decay per period q T (dimensionless; ours)",
            low=0.0,
            high=1.0,
            high_open=True,
        ),
        "gao_eps": gain(
            g["gao_eps"], "discrete reaching law: switching rate eps (units of s/s; ours)", low=0.0
        ),
        "reaching_law": Param(
            "default",
            "reaching law of smc, pid-smc-eq and pid-smc (default: each one's own, constant "
            "for smc and pid-smc-eq, power-exponential for pid-smc; super-twisting and "
            "discrete are ours)",
            choices=REACHING_LAWS,
            kind=str,
        ),
        "anti_windup": Param(
            "on",
            "hold the integral while the actuator limit saturates the command (acts where "
            "the scenario has a limit; off: the paper's law)",
            choices=("on", "off"),
            kind=str,
        ),
        "switching": Param(
            "default",
            "switching function of the reaching law (default: sat for pid-smc, sign for "
            "smc and pid-smc-eq; super-twisting and discrete switch with sign)",
            choices=SWITCHINGS,
            kind=str,
        ),
        "dist": Param(
            "none",
            "disturbance shape",
            choices=("none", "sine", "step", "impulse", "pulse"),
            kind=str,
        ),
        "dist_amp": Param(
            0.0,
            "sine/step amplitude, or impulse/pulse area (units of d, times s for areas)",
            low=-1e6,
            high=1e6,
            batchable=True,
        ),
        "dist_omega": Param(
            1.0, "sine frequency (rad/s)", low=0.0, low_open=True, high=1e6, batchable=True
        ),
        "dist_time": Param(1.0, "step/impulse/pulse onset (s)", low=0.0),
        "dist_width": Param(0.05, "pulse width (s)", low=0.0, low_open=True),
        "noise_std": Param(
            0.0, "std of additive white disturbance noise per physics step (units of d)", low=0.0
        ),
        "success_tol": Param(
            0.05,
            "success: largest |error| over each final window (units of the output)",
            low=0.0,
            low_open=True,
        ),
        "success_window": Param(
            2.0,
            "success: the final window of each set point and of the run (s)",
            low=0.0,
            low_open=True,
        ),
        "seed": Param(0, "seed of the disturbance and sensor noise streams", kind=int, low=0),
        "run_index": Param(
            -1,
            "index of the run's noise streams, (seed, run_index); -1: the run's place in its batch",
            kind=int,
            low=-1,
            high=2**53,
            batchable=True,
        ),
        "delay_periods": Param(
            0,
            "control delay in whole control periods",
            kind=int,
            low=0,
            high=1000,
            batchable=True,
        ),
        "delay_steps": Param(
            0,
            "control delay in physics steps (adds to delay_periods)",
            kind=int,
            low=0,
            high=100_000,
            batchable=True,
        ),
        "delay_comp": Param(
            "off",
            "predict the state over delay_periods with the nominal model and the commands in "
            "flight, and track the reference delay_periods ahead (on; whole periods only)",
            choices=("off", "on"),
            kind=str,
        ),
    }
