"""Named scenarios shared by the CLI, the tests and the benchmarks.

A scenario is a plant, a set of documented parameters with defaults, and a description.
:func:`load` validates overrides (``--set key=value``) before anything runs: an unknown
key or a bad value is a ``ValueError`` that names the key and lists the valid ones.
:func:`run` builds the plant, the controller and the disturbance and simulates; numeric
parameters may be given per run as ``(n,)`` arrays (``batch=``), e.g. a swarm's gains.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from smcsim.controllers import CONTROLLERS, build_controller
from smcsim.disturbances import (
    Disturbance,
    Impulse,
    NoDisturbance,
    Noise,
    Pulse,
    SineDisturbance,
    StepDisturbance,
    Sum,
)
from smcsim.engine import simulate, substeps
from smcsim.laws import REACHING_LAWS
from smcsim.metrics import compute_metrics, swingup_metrics
from smcsim.plants.cartpole import CartPoleNominal, CartPoleParams, build_model
from smcsim.plants.mujoco_cartpole import MujocoCartPole
from smcsim.plants.tank import TankNominal, TankParams, TankPlant
from smcsim.plants.vdp import VanDerPolNominal, VanDerPolParams, VanDerPolPlant
from smcsim.references import Constant, Sine, Steps
from smcsim.result import SimResult
from smcsim.swingup import SwingUpController

__all__ = [
    "SCENARIOS",
    "Param",
    "Scenario",
    "ScenarioConfig",
    "load",
    "register",
    "run",
    "scenario_metrics",
]


@dataclass(frozen=True)
class Param:
    """One scenario parameter: default, type, allowed range or choices, and meaning.

    Numbers must be finite unless ``allow_inf`` (a limit, ``inf`` meaning none); ``nan``
    is accepted only where ``allow_nan`` (a "true" plant parameter, ``nan`` meaning the
    controller model's value).
    """

    default: Any
    doc: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] | None = None
    kind: type = float
    batchable: bool = False
    allow_inf: bool = False
    allow_nan: bool = False

    def parse(self, key: str, raw: Any) -> Any:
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

    def interval(self) -> str:
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        left = "(" if (self.low_open or self.low is None) else "["
        right = "]" if (self.high is not None or self.allow_inf) else ")"
        return f"{left}{lo}, {hi}{right}"

    def check(self, key: str, arr: np.ndarray) -> None:
        nan = np.isnan(arr)
        if nan.any() and not self.allow_nan:
            raise ValueError(f"{key} must be a number, got nan")
        values = arr[~nan]
        bad = np.zeros(values.shape, dtype=bool)
        if not self.allow_inf:
            bad |= np.isinf(values)
        if self.low is not None:
            bad |= (values <= self.low) if self.low_open else (values < self.low)
        if self.high is not None:
            bad |= values > self.high
        if np.any(bad):
            shown = values[bad][0] if values.ndim else values
            raise ValueError(f"{key} must lie in {self.interval()}, got {shown}")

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


GAIN_MAX = 1e6  # no gain of these laws is meaningful beyond this


def _gain(default: float, doc: str, **kw: Any) -> Param:
    return Param(default, doc, batchable=True, **{"high": GAIN_MAX, **kw})


def _state(default: float, doc: str, bound: float) -> Param:
    """An initial-state value, per run, within ``[-bound, bound]``."""
    return Param(default, doc, low=-bound, high=bound, batchable=True)


def _common(duration: float, control_period: float, physics_step: float) -> dict[str, Param]:
    return {
        "duration": Param(duration, "simulated time (s)", low=0.0, low_open=True),
        "control_period": Param(
            control_period, "control period, zero-order hold (s)", low=0.0, low_open=True
        ),
        "physics_step": Param(physics_step, "integration step (s)", low=1e-5),
        "transient": Param(1.0, "time after which rmse and max_abs_error are taken (s)", low=0.0),
        "kp": _gain(105.0, "surface gain Kp", low=0.0, low_open=True),
        "ki": _gain(4.0, "surface gain Ki", low=0.0),
        "kd": _gain(0.8, "surface gain Kd (unused for the tank)", low=0.0, low_open=True),
        "k": _gain(35.0, "reaching-law linear gain k (1/s)", low=0.0),
        "ksc": _gain(1.5, "switching gain ksc", low=0.0),
        "alpha": _gain(
            0.5, "power-rate exponent alpha (not given in the paper)", low=0.0, high=2.0
        ),
        "phi": _gain(
            0.5,
            "boundary-layer width phi (units of s; not given in the paper)",
            low=0.0,
            low_open=True,
        ),
        "lam": _gain(10.0, "1-SMC surface slope lambda (1/s)", low=0.0, low_open=True),
        "reaching_law": Param(
            "power-exponential", "reaching law of pid-smc", choices=REACHING_LAWS, kind=str
        ),
        "switching": Param(
            "sat", "switching function of pid-smc", choices=("sat", "sign"), kind=str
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
        ),
        "dist_omega": Param(1.0, "sine frequency (rad/s)", low=0.0, low_open=True),
        "dist_time": Param(1.0, "step/impulse/pulse onset (s)", low=0.0),
        "dist_width": Param(0.05, "pulse width (s)", low=0.0, low_open=True),
        "noise_std": Param(
            0.0, "std of additive white disturbance noise per physics step (units of d)", low=0.0
        ),
        "seed": Param(0, "noise seed", kind=int, low=0),
    }


def _cartpole_params() -> dict[str, Param]:
    return {
        "theta0": _state(0.2, "initial pole angle from upright (rad)", 100.0),
        "theta_dot0": _state(0.0, "initial pole rate (rad/s)", 1000.0),
        "x0": _state(0.0, "initial cart position (m; inside the track)", 100.0),
        "x_dot0": _state(0.0, "initial cart velocity (m/s)", 100.0),
        "force_limit": Param(
            math.inf,
            "actuator force limit (N; inf = none, as in the paper)",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
        "track_limit": Param(
            math.inf,
            "half track length, a hard slider limit (m; inf = none)",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
        "dist_channel": Param(
            "pole",
            "where d enters: pole (theta'' in rad/s^2), cart or tip (N)",
            choices=("pole", "cart", "tip"),
            kind=str,
        ),
        "integrator": Param(
            "Euler", "MuJoCo integrator", choices=("Euler", "RK4", "implicitfast"), kind=str
        ),
        "pid_kp": _gain(40.0, "PID baseline Kp (N/rad)", low=0.0),
        "pid_ki": _gain(10.0, "PID baseline Ki (N/(rad s))", low=0.0),
        "pid_kd": _gain(4.0, "PID baseline Kd (N s/rad)", low=0.0),
        "balance_law": Param(
            "pid-smc",
            "balance law of the swing-up controller after capture",
            choices=tuple(CONTROLLERS),
            kind=str,
        ),
        "cart_mass": Param(1.0, "controller's model: cart mass (kg)", low=0.0, low_open=True),
        "pole_mass": Param(0.1, "controller's model: pole mass (kg)", low=0.0, low_open=True),
        "pole_inertia": Param(
            0.006, "controller's model: pole inertia about its centre of mass (kg m^2)", low=0.0
        ),
        "pole_com": Param(
            0.3, "controller's model: hinge to pole centre of mass (m)", low=0.0, low_open=True
        ),
        "true_cart_mass": _gain(
            math.nan,
            "plant's cart mass (kg; nan = the model's)",
            low=0.0,
            low_open=True,
            allow_nan=True,
        ),
        "true_pole_mass": _gain(
            math.nan,
            "plant's pole mass (kg; nan = the model's)",
            low=0.0,
            low_open=True,
            allow_nan=True,
        ),
        "true_pole_inertia": _gain(
            math.nan, "plant's pole inertia (kg m^2; nan = the model's)", low=0.0, allow_nan=True
        ),
        "true_pole_com": _gain(
            math.nan,
            "plant's centre-of-mass distance (m; nan = the model's)",
            low=0.0,
            low_open=True,
            allow_nan=True,
        ),
    }


def _tank_params() -> dict[str, Param]:
    return {
        "level0": Param(20.0, "initial level (cm)", low=0.5, high=70.0, batchable=True),
        "ref_levels": Param("30,35", "set points (cm), comma separated", kind=str),
        "ref_times": Param("0,400", "times the set points start (s), comma separated", kind=str),
        "leak_k": Param(5.0, "leak coefficient ((L/h)/sqrt(cm))", low=0.0),
        "leak_time": Param(800.0, "time the leak opens (s)", low=0.0),
        "discharge": Param(
            55.0,
            "controller's model: discharge coefficient ((L/h)/sqrt(cm))",
            low=0.0,
            low_open=True,
        ),
        "true_discharge": _gain(
            math.nan,
            "plant's discharge coefficient (nan = the model's)",
            low=0.0,
            low_open=True,
            allow_nan=True,
        ),
        "pid_kp": _gain(20.0, "PID baseline Kp ((L/h)/cm)", low=0.0),
        "pid_ki": _gain(0.5, "PID baseline Ki ((L/h)/(cm s))", low=0.0),
        "pid_kd": _gain(0.0, "PID baseline Kd ((L/h) s/cm)", low=0.0),
    }


def _vdp_params() -> dict[str, Param]:
    return {
        "x10": _state(math.pi / 60, "initial x1", 100.0),
        "x20": _state(0.0, "initial x2", 100.0),
        "ref_amp": Param(0.1, "reference amplitude of y_d = a sin(w t)", low=-100.0, high=100.0),
        "ref_omega": Param(1.0, "reference frequency (rad/s)", low=0.0, low_open=True),
        "true_stiffness": _gain(math.nan, "plant's stiffness a in -a x1 (nan = 2)", allow_nan=True),
        "true_damping": _gain(
            math.nan, "plant's damping mu in mu (1 - x1^2) x2 (nan = 3)", allow_nan=True
        ),
        "pid_kp": _gain(100.0, "PID baseline Kp", low=0.0),
        "pid_ki": _gain(50.0, "PID baseline Ki", low=0.0),
        "pid_kd": _gain(20.0, "PID baseline Kd", low=0.0),
    }


PLANT_PARAMS: dict[str, Callable[[], dict[str, Param]]] = {
    "cartpole": _cartpole_params,
    "tank": _tank_params,
    "vdp": _vdp_params,
}


@dataclass(frozen=True)
class Scenario:
    name: str
    plant: str
    description: str
    defaults: Mapping[str, Any]
    common: tuple[float, float, float]  # duration, control period, physics step
    step_response: bool = True
    paper_table: Mapping[str, Mapping[str, float]] | None = None
    default_controller: str = "pid-smc"
    swingup_criteria: bool = False

    @property
    def controllers(self) -> tuple[str, ...]:
        """Controller names this scenario accepts (``swingup`` only on the cart-pole)."""
        extra = ("swingup",) if self.plant == "cartpole" else ()
        return (*CONTROLLERS, *extra)

    def schema(self) -> dict[str, Param]:
        schema = _common(*self.common)
        schema.update(PLANT_PARAMS[self.plant]())
        for key, value in self.defaults.items():
            base = schema[key]
            schema[key] = replace(base, default=value)
        return schema


@dataclass(frozen=True)
class ScenarioConfig:
    """A scenario with validated values for every parameter."""

    scenario: Scenario
    values: Mapping[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.scenario.name

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def with_overrides(self, overrides: Mapping[str, Any]) -> ScenarioConfig:
        schema = self.scenario.schema()
        values = dict(self.values)
        for key, raw in overrides.items():
            if key not in schema:
                raise ValueError(
                    f"unknown parameter {key!r} for scenario {self.name}; valid keys: "
                    f"{', '.join(sorted(schema))}"
                )
            values[key] = schema[key].parse(key, raw)
        _check_consistency(self.scenario, values)
        return ScenarioConfig(self.scenario, MappingProxyType(values))


SCENARIOS: dict[str, Scenario] = {}


def register(scenario: Scenario) -> Scenario:
    if scenario.name in SCENARIOS:
        raise ValueError(f"scenario {scenario.name!r} is already registered")
    unknown = set(scenario.defaults) - set(_common(1, 1, 1)) - set(PLANT_PARAMS[scenario.plant]())
    if unknown:
        raise ValueError(f"scenario {scenario.name}: unknown default keys {sorted(unknown)}")
    SCENARIOS[scenario.name] = scenario
    return scenario


def load(name: str, overrides: Mapping[str, Any] | None = None) -> ScenarioConfig:
    """A validated scenario configuration by name, with ``overrides`` applied."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; scenarios: {', '.join(SCENARIOS)}")
    scenario = SCENARIOS[name]
    base = ScenarioConfig(
        scenario, MappingProxyType({k: p.default for k, p in scenario.schema().items()})
    )
    return base.with_overrides(overrides or {})


def _floats(text: str, key: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{key} must be comma-separated numbers, got {text!r}") from None


def _check_consistency(scenario: Scenario, v: Mapping[str, Any]) -> None:
    substeps(v["control_period"], v["physics_step"])
    if v["control_period"] > v["duration"]:
        raise ValueError("control_period must not exceed duration")
    if scenario.plant == "tank":
        levels, times = _floats(v["ref_levels"], "ref_levels"), _floats(v["ref_times"], "ref_times")
        if len(levels) != len(times):
            raise ValueError("ref_levels and ref_times must have the same number of entries")
        if any(not 0.5 <= lv <= 70.0 for lv in levels):
            raise ValueError(f"ref_levels must lie in [0.5, 70] cm, got {levels}")
        Steps(times, levels)  # validates the times
    if scenario.plant == "cartpole" and v["physics_step"] > 0.05:
        raise ValueError("physics_step must be <= 0.05 s for the cart-pole")
    if scenario.plant == "cartpole" and abs(v["x0"]) >= v["track_limit"] - 1e-3:
        raise ValueError(
            f"x0 must lie inside the track, |x0| < track_limit - 1 mm = "
            f"{v['track_limit'] - 1e-3:g} m, got {v['x0']}"
        )


# ----------------------------------------------------------------------------- building


def _disturbance(v: Mapping[str, Any]) -> Disturbance:
    kind, amp = v["dist"], v["dist_amp"]
    parts: list[Disturbance] = []
    if kind == "sine":
        parts.append(SineDisturbance(amp, v["dist_omega"]))
    elif kind == "step":
        parts.append(StepDisturbance(amp, v["dist_time"]))
    elif kind == "impulse":
        parts.append(Impulse(amp, v["dist_time"]))
    elif kind == "pulse":
        parts.append(Pulse(amp, v["dist_time"], v["dist_width"]))
    if v["noise_std"] > 0:
        parts.append(Noise(v["noise_std"], v["seed"]))
    if not parts:
        return NoDisturbance()
    return parts[0] if len(parts) == 1 else Sum(tuple(parts))


def _batched(v: Mapping[str, Any], batch: Mapping[str, np.ndarray], key: str, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(batch.get(key, v[key]), dtype=np.float64), (n,)).copy()


def _true(v, batch, key: str, nominal: float, n: int) -> np.ndarray:
    arr = _batched(v, batch, key, n)
    return np.where(np.isnan(arr), nominal, arr)


@dataclass(frozen=True)
class Setup:
    """Everything :func:`smcsim.engine.simulate` needs for a scenario."""

    plant: Any
    controller: Any
    x0: np.ndarray
    kwargs: dict[str, Any]


def _gains(v: Mapping[str, Any], batch: Mapping[str, np.ndarray], n: int) -> dict[str, Any]:
    gains: dict[str, Any] = {}
    for key in ("kp", "ki", "kd", "k", "ksc", "alpha", "phi", "lam", "pid_kp", "pid_ki", "pid_kd"):
        value = batch.get(key, v[key])
        gains[key] = (
            np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()
            if key in batch
            else value
        )
    gains["reaching_law"] = v["reaching_law"]
    gains["switching"] = v["switching"]
    return gains


def build(
    config: ScenarioConfig,
    controller: str,
    *,
    n: int = 1,
    batch: Mapping[str, np.ndarray] | None = None,
) -> Setup:
    """Plant, controller and initial states for ``n`` runs of ``config``."""
    batch = dict(batch or {})
    schema = config.scenario.schema()
    for key, arr in batch.items():
        if key not in schema or not schema[key].batchable:
            allowed = sorted(k for k, p in schema.items() if p.batchable)
            raise ValueError(f"{key!r} cannot vary per run; batchable keys: {', '.join(allowed)}")
        arr = np.asarray(arr, dtype=np.float64)
        if arr.shape not in ((), (n,)):
            raise ValueError(f"batch[{key!r}] must have shape ({n},), got {arr.shape}")
        schema[key].check(key, arr)
    allowed_controllers = config.scenario.controllers
    if controller not in allowed_controllers:
        raise ValueError(
            f"unknown controller {controller!r} for {config.name}; controllers: "
            f"{', '.join(allowed_controllers)}"
        )
    v = config.values
    plant_kind = config.scenario.plant
    gains = _gains(v, batch, n)
    period = v["control_period"]
    common: dict[str, Any] = dict(
        duration=v["duration"],
        control_period=period,
        physics_step=v["physics_step"],
        disturbance=_disturbance(v),
    )
    if plant_kind == "cartpole":
        nominal = CartPoleParams(v["cart_mass"], v["pole_mass"], v["pole_inertia"], v["pole_com"])
        truth_keys = ("true_cart_mass", "true_pole_mass", "true_pole_inertia", "true_pole_com")
        mismatch = any(not math.isnan(v[k]) for k in truth_keys) or any(
            k in batch for k in truth_keys
        )
        force_limit = None if math.isinf(v["force_limit"]) else v["force_limit"]
        track_limit = None if math.isinf(v["track_limit"]) else v["track_limit"]
        model = build_model(
            track_limit=track_limit,
            force_limit=force_limit,
            physics_step=v["physics_step"],
            integrator=v["integrator"],
        )
        truth = None
        if mismatch:
            truth = CartPoleParams(
                _true(v, batch, "true_cart_mass", nominal.cart_mass, n),
                _true(v, batch, "true_pole_mass", nominal.pole_mass, n),
                _true(v, batch, "true_pole_inertia", nominal.pole_inertia, n),
                _true(v, batch, "true_pole_com", nominal.pole_com, n),
            )
        plant = MujocoCartPole(
            model, params=truth, channel=v["dist_channel"], wrap_output=controller == "swingup"
        )
        model_obj = CartPoleNominal(nominal)
        x0 = np.stack(
            [_batched(v, batch, k, n) for k in ("x0", "theta0", "x_dot0", "theta_dot0")], axis=1
        )
        limits = None if force_limit is None else (-force_limit, force_limit)
        common.update(
            reference=Constant(0.0),
            control_limits=limits,
            track_limit=track_limit,
            output_units="rad",
            control_units="N",
        )
        input_sign = -1.0
    elif plant_kind == "tank":
        model_obj = TankNominal(TankParams(discharge=v["discharge"]))
        truth = TankParams(discharge=_true(v, batch, "true_discharge", v["discharge"], n))
        plant = TankPlant(truth, leak_k=v["leak_k"], leak_time_s=v["leak_time"])
        x0 = _batched(v, batch, "level0", n)[:, None]
        ref = Steps(_floats(v["ref_times"], "ref_times"), _floats(v["ref_levels"], "ref_levels"))
        common.update(
            reference=ref,
            control_limits=(0.0, float(truth.inflow_max_lph)),
            output_units="cm",
            control_units="L/h",
        )
        input_sign = 1.0
    else:
        model_obj = VanDerPolNominal()
        truth = VanDerPolParams(
            _true(v, batch, "true_stiffness", 2.0, n), _true(v, batch, "true_damping", 3.0, n)
        )
        plant = VanDerPolPlant(truth)
        x0 = np.stack([_batched(v, batch, "x10", n), _batched(v, batch, "x20", n)], axis=1)
        common.update(
            reference=Sine(v["ref_amp"], v["ref_omega"]), output_units="", control_units=""
        )
        input_sign = 1.0
    if controller == "swingup":
        balance = build_controller(
            v["balance_law"],
            model=model_obj,
            gains=gains,
            control_period=period,
            input_sign=input_sign,
        )
        ctrl: Any = SwingUpController(
            params=nominal,
            balance=balance,
            force_limit=_required(force_limit, "force_limit"),
            track_limit=track_limit,
        )
        common["mode_names"] = ctrl.mode_names
    else:
        ctrl = build_controller(
            controller, model=model_obj, gains=gains, control_period=period, input_sign=input_sign
        )
    common["meta"] = {
        "scenario": config.name,
        "controller": controller,
        "plant": plant_kind,
        "sliding_slope": _sliding_slope(ctrl),
    }
    return Setup(plant, ctrl, x0, common)


def _sliding_slope(controller: Any) -> float | None:
    """``Kp / Kd`` of the (first run's) surface: the sliding line ``e' = -slope e`` at z = 0."""
    law = getattr(controller, "balance", controller)
    surface = getattr(law, "surface", None)
    if surface is None or surface.relative_degree != 2:
        return None
    return float(np.ravel(surface.kp)[0] / np.ravel(surface.kd)[0])


def _required(value: float | None, key: str) -> float:
    if value is None:
        raise ValueError(f"{key} must be finite for the swing-up controller")
    return value


def run(
    config: ScenarioConfig,
    controller: str | None = None,
    *,
    n: int = 1,
    batch: Mapping[str, np.ndarray] | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Simulate ``n`` runs of a scenario with one controller (``batch``: per-run values).

    ``controller`` defaults to the scenario's own (``swingup`` for ``cartpole-swingup``).
    """
    setup = build(config, controller or config.scenario.default_controller, n=n, batch=batch)
    return simulate(setup.plant, setup.controller, x0=setup.x0, progress=progress, **setup.kwargs)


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
        out.update(
            swingup_metrics(
                result, i, force_limit=config["force_limit"], track_limit=config["track_limit"]
            )
        )
    return out


# ----------------------------------------------------------------------------- registry

register(
    Scenario(
        "cartpole-balance",
        "cartpole",
        "Pole from 0.2 rad, d = 10 sin t in the pole channel, paper gains, no force or track "
        "limit (the cart drifts freely, as in the paper), 10 s.",
        {"dist": "sine", "dist_amp": 10.0, "dist_omega": 1.0},
        (10.0, 0.01, 0.001),
        paper_table=MappingProxyType(
            {
                "smc": {"rise_time_s": 0.35, "settling_time_s": 0.55},
                "pid-smc-eq": {"rise_time_s": 0.1, "settling_time_s": 0.125},
                "pid-smc": {"rise_time_s": 0.02, "settling_time_s": 0.02},
            }
        ),
    )
)
register(
    Scenario(
        "cartpole-impulse",
        "cartpole",
        "Pole upright at rest, the paper's 1000 delta(10 t) = impulse of area 100 rad/s in the "
        "pole channel at t = 1 s, applied literally (one physics step); dist=pulse with "
        "dist_width gives the finite version. Paper gains, no limits, 5 s.",
        {"theta0": 0.0, "dist": "impulse", "dist_amp": 100.0, "dist_time": 1.0},
        (5.0, 0.01, 0.001),
    )
)
register(
    Scenario(
        "tank-leak",
        "tank",
        "Level from 20 cm: set point 30 cm, 35 cm from 400 s, a leak 5 sqrt(h) L/h opens at "
        "800 s; inflow limited to [0, 400] L/h; paper gains (Ki 4.2), 0.1 s control period, "
        "1200 s.",
        {"ki": 4.2, "transient": 100.0},
        (1200.0, 0.1, 0.01),
    )
)
register(
    Scenario(
        "vdp-track",
        "vdp",
        "Van der Pol from [pi/60, 0], y_d = 0.1 sin t, d = 10 sin t, paper gains (Ki 8), "
        "0.01 s control period, 20 s; rmse/max error after 2 s.",
        {"ki": 8.0, "dist": "sine", "dist_amp": 10.0, "transient": 2.0},
        (20.0, 0.01, 0.001),
        step_response=False,
    )
)
register(
    Scenario(
        "cartpole-swingup",
        "cartpole",
        "Pole hanging at rest (theta = pi), force limit 10 N, track +-1.5 m as a hard slider "
        "limit, no disturbance, 10 s; swing-up controller with the PID-SMC (paper surface, "
        "k = 5) after capture. Success: force within the limit, slider limit never hit, "
        "|theta| < 0.05 rad and |x| < 0.1 m over the last 2 s.",
        {"theta0": math.pi, "force_limit": 10.0, "track_limit": 1.5, "k": 5.0, "transient": 8.0},
        (10.0, 0.01, 0.001),
        default_controller="swingup",
        swingup_criteria=True,
    )
)
