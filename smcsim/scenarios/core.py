"""The scenario registry and the one path from parameters to a simulation.

A :class:`Family` is a kind of plant: its parameter table, its consistency checks, a
typed builder ``build_spec(values, batch, n, controller) -> SimSpec`` and any controllers
of its own (the cart-pole's swing-up). A :class:`Scenario` is a family with defaults
and a description. :func:`load` validates overrides before anything runs; :func:`build`
makes the :class:`~smcsim.sim.spec.SimSpec` and the controller for it; :func:`run`
simulates. The CLI, the environments, the benchmarks and the tuning and study commands
all go through :func:`build`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np

from smcsim._validate import check_kind, check_mapping, substeps
from smcsim.control.controllers import CONTROLLERS, GAIN_KEYS, build_controller, needed_gains
from smcsim.control.prediction import DelayCompensated
from smcsim.result import SimResult
from smcsim.scenarios.params import Param, common_params
from smcsim.sim import fused, references
from smcsim.sim.disturbances import (
    Disturbance,
    Impulse,
    NoDisturbance,
    Noise,
    Pulse,
    SensorNoise,
    SineDisturbance,
    StepDisturbance,
    Sum,
)
from smcsim.sim.engine import Controller, StopRule, simulate
from smcsim.sim.spec import SimSpec

__all__ = [
    "FAMILIES",
    "SCENARIOS",
    "SCENES",
    "Family",
    "Scenario",
    "ScenarioConfig",
    "Setup",
    "View",
    "build",
    "check_config",
    "check_gains_read",
    "delay_of",
    "disturbance_of",
    "gains_read",
    "load",
    "register",
    "resolve_controller",
    "run",
    "sensor_noise_of",
]

Values = Mapping[str, Any]
Batch = Mapping[str, np.ndarray]
# extra controller of a family: (values, batch, n, spec, gains) -> controller
ControllerBuilder = Callable[[Values, Batch, int, SimSpec, dict[str, Any]], Controller]


# how the viewer draws a family's plant (smcsim.viz.scenes): in 3-D from its MuJoCo
# model's geoms, as a vessel's outline, level and inflow, or as its state in the plane
SCENES = ("mujoco", "vessel", "state")


@dataclass(frozen=True)
class View:
    """How the viewer shows a family's plant: one of :data:`SCENES`, and the view's title."""

    scene: str = "state"
    title: str = "state"

    def __post_init__(self) -> None:
        if self.scene not in SCENES:
            raise ValueError(f"View.scene must be one of {', '.join(SCENES)}, got {self.scene!r}")


@dataclass(frozen=True)
class Family:
    """A kind of plant, all it needs in one record: parameters, checks, a typed builder,
    its own controllers, its sensor-noise keys, the held-out cases a tuning run scores its
    gains on, and how the viewer draws it. A family is one module of
    :mod:`smcsim.scenarios` (plus, for an analytic plant, its kernel functions)."""

    name: str
    params: Callable[[], dict[str, Param]]
    build_spec: Callable[[Values, Batch, int, str], SimSpec]
    check: Callable[[Values], None] = lambda values: None
    controllers: Mapping[str, ControllerBuilder] = field(default_factory=dict)
    # per-run values the simulator itself may reject (MuJoCo's compiler), checked up front
    check_values: Callable[[Values, Batch], None] = lambda values, batch: None
    # the sensor-noise keys, one per plant state in state order (build applies them)
    noise_keys: tuple[str, ...] = ()
    # held-out tuning cases of a configured scenario (ScenarioConfig -> override dicts):
    # other initial states, disturbances and true-plant errors than the tuning case
    held_out: Callable[[Any], list[dict[str, Any]]] = lambda config: []
    view: View = View()


FAMILIES: dict[str, Family] = {}
SCENARIOS: dict[str, Scenario] = {}


@dataclass(frozen=True)
class Scenario:
    name: str
    family: Family
    description: str
    defaults: Mapping[str, Any]
    common: tuple[float, float, float]  # duration, control period, physics step
    step_response: bool = True
    paper_table: Mapping[str, Mapping[str, float]] | None = None
    default_controller: str = "pid-smc"
    swingup_criteria: bool = False

    @property
    def plant(self) -> str:
        """The family's name (``cartpole``, ``tank``, ``vdp``)."""
        return self.family.name

    @property
    def primary_metric(self) -> str:
        """The metric a study ranks its worst samples by: the largest |theta| over the
        success window for a swing-up, the largest |e| over it otherwise."""
        return "final_max_abs_theta_rad" if self.swingup_criteria else "final_max_abs_error"

    @property
    def controllers(self) -> tuple[str, ...]:
        """Controller names this scenario accepts (the library's, then the family's own)."""
        return (*CONTROLLERS, *self.family.controllers)

    def schema(self) -> dict[str, Param]:
        """Every parameter of the scenario, with its defaults (a new dict each call)."""
        return dict(self._schema)

    @cached_property
    def _schema(self) -> Mapping[str, Param]:
        # built once per scenario: every build (each call of a tuning run) checks against it
        schema = common_params(*self.common)
        schema.update(self.family.params())
        for key, value in self.defaults.items():
            schema[key] = replace(schema[key], default=value)
        return MappingProxyType(schema)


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
        check_mapping(overrides, "overrides", "parameter names to values")
        schema = self.scenario.schema()
        values = dict(self.values)
        for key, raw in overrides.items():
            if key not in schema:
                raise ValueError(
                    f"unknown parameter {key!r} for scenario {self.name}; valid keys: "
                    f"{', '.join(sorted(schema))}"
                )
            values[key] = schema[key].parse(key, raw)
        _check_common(values)
        self.scenario.family.check(values)
        return ScenarioConfig(self.scenario, MappingProxyType(values))


def register(scenario: Scenario) -> Scenario:
    if scenario.name in SCENARIOS:
        raise ValueError(f"scenario {scenario.name!r} is already registered")
    known = set(common_params(1, 1, 1)) | set(scenario.family.params())
    unknown = set(scenario.defaults) - known
    if unknown:
        raise ValueError(f"scenario {scenario.name}: unknown default keys {sorted(unknown)}")
    FAMILIES.setdefault(scenario.family.name, scenario.family)
    SCENARIOS[scenario.name] = scenario
    return scenario


def check_config(value: object, name: str = "config") -> None:
    """``TypeError`` unless ``value`` is a scenario configuration (of :func:`load`)."""
    if not isinstance(value, ScenarioConfig):
        raise TypeError(
            f"{name} must be a ScenarioConfig (smcsim.load(name, overrides)), got "
            f"{type(value).__name__} {value!r:.60}"
        )


def load(name: str, overrides: Mapping[str, Any] | None = None) -> ScenarioConfig:
    """A validated scenario configuration by name, with ``overrides`` applied."""
    check_kind(name, "name", str, "a scenario name (a string)")
    if overrides is not None:
        check_mapping(overrides, "overrides", "parameter names to values")
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; scenarios: {', '.join(SCENARIOS)}")
    scenario = SCENARIOS[name]
    base = ScenarioConfig(
        scenario, MappingProxyType({k: p.default for k, p in scenario.schema().items()})
    )
    return base.with_overrides(overrides or {})


def overrides_of(config: ScenarioConfig) -> dict[str, Any]:
    """The values of ``config`` that differ from its scenario's defaults: ``load(name,
    overrides_of(config))`` is ``config`` again (JSON-ready: no NaN default is listed)."""
    base = config.scenario.schema()
    out = {}
    for key, value in config.values.items():
        default = base[key].default
        same = value == default or (
            isinstance(value, float)
            and isinstance(default, float)
            and math.isnan(value)
            and math.isnan(default)
        )
        if not same:
            out[key] = value
    return out


def _check_common(v: Values) -> None:
    substeps(v["control_period"], v["physics_step"])
    if v["control_period"] > v["duration"]:
        raise ValueError("control_period must not exceed duration")


# ----------------------------------------------------------------------------- building


def disturbance_of(v: Values, batch: Batch | None = None, n: int = 1) -> Disturbance:
    """The disturbance the values describe (``dist``, ``dist_amp``, ``dist_omega`` and
    ``noise_std``); ``dist_amp`` and ``dist_omega`` may be per run in ``batch``."""
    batch = batch or {}
    kind = v["dist"]
    per = {k: per_run(v, batch, k, n)[:, None] for k in ("dist_amp", "dist_omega") if k in batch}
    amp, omega = per.get("dist_amp", v["dist_amp"]), per.get("dist_omega", v["dist_omega"])
    parts: list[Disturbance] = []
    if kind == "sine":
        parts.append(SineDisturbance(amp, omega))
    elif kind == "step":
        parts.append(StepDisturbance(amp, v["dist_time"]))
    elif kind == "impulse":
        parts.append(Impulse(amp, v["dist_time"]))
    elif kind == "pulse":
        parts.append(Pulse(amp, v["dist_time"], v["dist_width"]))
    if v["noise_std"] > 0:
        parts.append(Noise(v["noise_std"], v["seed"], streams_of(v, batch, n)))
    if not parts:
        return NoDisturbance()
    return parts[0] if len(parts) == 1 else Sum(tuple(parts))


def streams_of(v: Values, batch: Batch, n: int) -> np.ndarray | None:
    """The runs' noise stream indices (``run_index``), or ``None`` for ``0..n-1``."""
    if "run_index" not in batch and v["run_index"] < 0:
        return None
    index = per_run(v, batch, "run_index", n).astype(np.int64)
    return np.where(index < 0, np.arange(n), index)


def sensor_noise_of(v: Values, batch: Batch, n: int, keys: tuple[str, ...]) -> SensorNoise | None:
    """The sensor noise of ``keys`` (one ``noise_*`` key per state, in state order)."""
    if not any(k in batch for k in keys) and not any(v[k] > 0 for k in keys):
        return None
    std = np.stack([per_run(v, batch, k, n) for k in keys], axis=1)
    return SensorNoise(std, v["seed"], streams_of(v, batch, n))


def _compensated(ctrl: Controller, v: Values, batch: Batch, n: int, spec: SimSpec) -> Controller:
    """``ctrl`` predicting over its delay (``delay_comp=on``)."""
    if "delay_steps" in batch or v["delay_steps"]:
        raise ValueError("delay_comp=on predicts whole control periods: delay_steps must be 0")
    periods = per_run(v, batch, "delay_periods", n).astype(np.int64)
    # the delayed loop runs in Python: the wrapped law in one compiled call where it can
    inner = fused.CompiledController(ctrl, n) if fused.compilable(ctrl) else ctrl
    return DelayCompensated(
        inner,
        spec.nominal,
        periods if "delay_periods" in batch else int(v["delay_periods"]),
        spec.control_period,
        spec.control_limits,
        functools.partial(references.table, spec.reference),
    )


def delay_of(v: Values, batch: Batch, n: int, nsub: int) -> np.ndarray | None:
    """Per-run control delay in physics steps, or ``None`` for none."""
    keys = ("delay_periods", "delay_steps")
    if not any(k in batch for k in keys) and not any(v[k] for k in keys):
        return None
    periods, steps = (per_run(v, batch, k, n).astype(np.int64) for k in keys)
    return periods * nsub + steps


def per_run(v: Values, batch: Batch, key: str, n: int) -> np.ndarray:
    """``(n,)`` values of ``key``: the batch's own, or the scalar broadcast."""
    return np.broadcast_to(np.asarray(batch.get(key, v[key]), dtype=np.float64), (n,)).copy()


def true_value(v: Values, batch: Batch, key: str, nominal: float, n: int) -> np.ndarray:
    """``(n,)`` values of a ``true_*`` key, ``nan`` meaning the nominal value."""
    arr = per_run(v, batch, key, n)
    return np.where(np.isnan(arr), nominal, arr)


def gains_of(v: Values, batch: Batch, n: int) -> dict[str, Any]:
    """The controller's gains: scalars, or ``(n,)`` where the batch gives them per run
    (of :data:`smcsim.control.controllers.GAIN_KEYS`, those the family has)."""
    gains: dict[str, Any] = {
        key: per_run(v, batch, key, n) if key in batch else v[key] for key in GAIN_KEYS if key in v
    }
    gains["reaching_law"] = v["reaching_law"]
    gains["switching"] = v["switching"]
    return gains


@dataclass(frozen=True)
class Setup:
    """A scenario built for ``n`` runs: the spec and the controller built for it."""

    spec: SimSpec
    controller: Controller

    @property
    def plant(self):
        return self.spec.plant


def _check_batch(config: ScenarioConfig, batch: Batch, n: int, simulator: bool = True) -> None:
    schema = config.scenario.schema()
    for key, arr in batch.items():
        if key not in schema or not schema[key].batchable:
            allowed = sorted(k for k, p in schema.items() if p.batchable)
            raise ValueError(f"{key!r} cannot vary per run; batchable keys: {', '.join(allowed)}")
        arr = np.asarray(arr, dtype=np.float64)
        if arr.shape not in ((), (n,)):
            raise ValueError(f"batch[{key!r}] must have shape ({n},), got {arr.shape}")
        schema[key].check(key, arr)
    if simulator:
        config.scenario.family.check_values(config.values, batch)


def _unknown_controller(config: ScenarioConfig, name: str) -> str:
    names = list(config.scenario.controllers)
    if "swingup" in names:
        names.append("swingup+LAW")
    return f"unknown controller {name!r} for {config.name}; controllers: {', '.join(names)}"


def resolve_controller(
    config: ScenarioConfig, name: str | None = None
) -> tuple[ScenarioConfig, str]:
    """A controller name as every command takes it: ``(config, controller)`` to build.

    ``None`` is the scenario's own; any of its controllers; ``swingup+LAW`` the swing-up
    with balance law ``LAW`` (``balance_law`` set in the returned config). ``ValueError``
    naming the valid names otherwise.
    """
    name = config.scenario.default_controller if name is None else name
    base, plus, law = name.partition("+")
    if plus:
        if base != "swingup" or "swingup" not in config.scenario.controllers:
            raise ValueError(f"--controller {name}: only swingup+LAW takes a balance law")
        return config.with_overrides({"balance_law": law}), "swingup"
    if name not in config.scenario.controllers:
        raise ValueError(_unknown_controller(config, name))
    return config, name


def gains_read(config: ScenarioConfig, controller: str) -> frozenset[str] | None:
    """The law gains (:data:`GAIN_KEYS`, and ``balance_design``) that ``controller`` reads
    under ``config``: the balance law's after a swing-up; ``None`` for a controller this
    cannot tell (a user's policy, a family's own controller), which may read any."""
    v = config.values
    law = v["balance_law"] if controller == "swingup" else controller
    if law not in CONTROLLERS:
        return None
    if law == "lqr":
        read = {key for key in GAIN_KEYS if key.startswith("lqr_")}
        return frozenset(read | ({"balance_design"} if controller == "swingup" else set()))
    return frozenset(needed_gains(law, v))


# what check_gains_read checks: the law gains, and the swing-up's balance design
CHECKED_GAINS = frozenset({*GAIN_KEYS, "balance_design"})


def check_gains_read(runs: Sequence[tuple[ScenarioConfig, str]], given: Iterable[str]) -> None:
    """``ValueError`` for a law gain in ``given`` (the values set, or varied) that none of
    ``runs`` (``(config, controller)`` pairs, as resolved) reads, naming it and the
    controllers: nothing is accepted and then ignored."""
    read: set[str] = set()
    for config, controller in runs:
        gains = gains_read(config, controller)
        if gains is None:
            return
        read |= gains
    unread = sorted(CHECKED_GAINS.intersection(given) - read)
    if unread:
        names = ", ".join(
            f"swingup with balance_law={config['balance_law']}" if c == "swingup" else c
            for config, c in runs
        )
        it = "it" if len(unread) == 1 else "them"
        raise ValueError(
            f"{', '.join(unread)}: read by none of the controllers run ({names}); leave "
            f"{it} out, or run a controller that reads {it}"
        )


def build(
    config: ScenarioConfig,
    controller: str,
    *,
    n: int = 1,
    batch: Batch | None = None,
    drawn: bool = False,
) -> Setup:
    """The spec of ``n`` runs of ``config`` and the named controller built for it.

    ``batch`` gives per-run values of batchable parameters (gains, initial states,
    ``true_*`` plant parameters), each ``(n,)``. ``drawn``: the batch's values lie inside
    ranges whose ends the simulator's checks (``Family.check_values``) have already passed
    (an environment's draws from a parsed envelope), so they are not run again; every
    other check is.
    """
    check_config(config)
    check_kind(controller, "controller", str, "a controller name (a string)")
    if not isinstance(n, int | np.integer) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n must be a whole number of runs >= 1, got {n!r}")
    if batch is not None:
        check_mapping(batch, "batch", "parameter names to per-run values")
    batch = dict(batch or {})
    _check_batch(config, batch, n, simulator=not drawn)
    scenario = config.scenario
    if controller not in scenario.controllers:
        raise ValueError(_unknown_controller(config, controller))
    v = config.values
    spec = _with_loop(
        scenario.family, v, batch, n, scenario.family.build_spec(v, batch, n, controller)
    )
    gains = gains_of(v, batch, n)
    own = scenario.family.controllers.get(controller)
    if own is not None:
        ctrl = own(v, batch, n, spec, gains)
    else:
        ctrl = build_controller(
            controller,
            model=spec.nominal,
            gains=gains,
            control_period=spec.control_period,
            input_sign=spec.input_sign,
            windup_limits=windup_limits(v, spec),
        )
    if v["delay_comp"] == "on":
        ctrl = _compensated(ctrl, v, batch, n, spec)
    meta = {
        **spec.meta,
        "scenario": config.name,
        "controller": controller,
        "plant": scenario.plant,
        "scene": scenario.family.view.scene,  # how the viewer draws it (smcsim.viz.scenes)
        "sliding_slope": _sliding_slope(ctrl),
    }
    return Setup(replace(spec, meta=meta), ctrl)


def _with_loop(family: Family, v: Values, batch: Batch, n: int, spec: SimSpec) -> SimSpec:
    """The family's spec with the loop's variations of every scenario: control delay and
    sensor noise."""
    delay = delay_of(v, batch, n, spec.nsub)
    noise = sensor_noise_of(v, batch, n, family.noise_keys) if family.noise_keys else None
    if delay is None and noise is None:
        return spec
    return replace(spec, delay=delay, sensor_noise=noise)


def windup_limits(v: Values, spec: SimSpec) -> tuple[float, float] | None:
    """The actuator limits the laws' anti-windup uses (``anti_windup``), or ``None``."""
    return spec.control_limits if v["anti_windup"] == "on" else None


def _sliding_slope(controller: Any) -> float | None:
    """``Kp / Kd`` of the (first run's) surface: the sliding line ``e' = -slope e`` at z = 0."""
    law = getattr(controller, "balance", controller)
    surface = getattr(law, "surface", None)
    if surface is None or surface.relative_degree != 2:
        return None
    return float(np.ravel(surface.kp)[0] / np.ravel(surface.kd)[0])


def run(
    config: ScenarioConfig,
    controller: str | None = None,
    *,
    n: int = 1,
    batch: Batch | None = None,
    progress: Callable[[float], None] | None = None,
    stop: StopRule | None = None,
) -> SimResult:
    """Simulate ``n`` runs of a scenario with one controller (``batch``: per-run values).

    ``controller`` defaults to the scenario's own (``swingup`` for ``cartpole-swingup``);
    ``stop`` may end runs early (:class:`smcsim.sim.loops.StopRule`).
    """
    check_config(config)
    setup = build(config, controller or config.scenario.default_controller, n=n, batch=batch)
    return simulate(setup.spec, setup.controller, progress=progress, stop=stop)
