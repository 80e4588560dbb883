"""What an agent sees of a scenario and does to it: its observation, its action's scale and
its reward. The Gymnasium environments (:mod:`smcsim.adapters.gym`) and a user's policy
in a study (:mod:`smcsim.adapters.external`) share them, so that a policy trained in one
is judged in the other on the same terms.

- **Observation** (float64): the measured plant state in the plant's state order (sensor
  noise added, as a controller reads it), the output as the controllers read it (the
  cart-pole's swing-up angle wrapped to ``(-pi, pi]``); for the tank and Van der Pol also
  the reference ``r, r', r''`` and the time in the episode (s), which their plants and
  set points depend on. Bounds: the wrapped angle ``[-pi, pi]``, the time
  ``[0, duration]``; the rest is unbounded (sensor noise and a varied true track may take
  the cart past the nominal track).
- **Action**: one number in ``[-1, 1]``, the actuator's range: ``u = a * limit`` for a
  symmetric limit (the cart-pole's force, Van der Pol's input), ``u = lo + (a + 1) / 2 *
  (hi - lo)`` otherwise (the tank's inflow, ``0 .. inflow_max`` L/h). Values outside are
  clipped, as the motor would. A scenario without a limit gets :data:`ENV_LIMITS` in an
  environment (an agent's action needs a range).
- **Reward** per control period ``T`` (the tuning costs' units, negated): a swing-up
  scenario (``cartpole-swingup``, ``cartpole-balance-rig``) ``-T`` while the pole is
  outside the up band (``|theta| > 0.1 rad``), so the return is minus the time spent down
  (s); every other scenario ``-e^2 T``, so the return is minus the ISE of
  :func:`smcsim.compute_metrics`. A run that leaves its track or diverges ends there and
  gets, in its last step, its last period's reward once for each period left: it counts
  as if it stayed where it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smcsim import scenarios as sc
from smcsim.control.controllers import CHOICE_KEYS, GAIN_KEYS
from smcsim.control.swingup import PLANNER_SETTINGS
from smcsim.plants.cartpole import wrap_angle
from smcsim.sim.metrics import UP_ANGLE_RAD

__all__ = ["ENV_LIMITS", "Interface", "agent_config", "controller_keys", "env_config"]

# the actuator limit an environment gives a scenario that has none: (parameter, value)
ENV_LIMITS = {"cartpole": ("force_limit", 50.0), "vdp": ("u_limit", 50.0)}
_CONTROLLER_OPTIONS = (
    "anti_windup",
    "balance_law",
    "balance_design",
    "delay_comp",
    "swingup_mode",
    *PLANNER_SETTINGS,
)


def controller_keys(config: sc.ScenarioConfig) -> list[str]:
    """The scenario parameters only a controller reads (an environment refuses them: the
    agent is the controller)."""
    sc.check_config(config)
    names = {*GAIN_KEYS, *CHOICE_KEYS, *_CONTROLLER_OPTIONS}
    return sorted(k for k in config.scenario.schema() if k in names or k.startswith("swing_"))


def agent_config(scenario: str, overrides: dict | None = None) -> sc.ScenarioConfig:
    """The scenario with ``overrides``, a controller's parameters among them refused: an
    environment has no controller, the agent is one (``smcsim.make_policy`` builds one of
    ours for it)."""
    if not isinstance(scenario, str) or scenario not in sc.SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; scenarios: {', '.join(sc.SCENARIOS)}")
    overrides = dict(overrides or {})
    config = sc.load(scenario, overrides)
    refused = [k for k in controller_keys(config) if k in overrides]
    if refused:
        raise ValueError(
            f"{', '.join(refused)}: a controller's parameters, and an environment has no "
            "controller (the agent is one; smcsim.make_policy builds ours for it)"
        )
    return config


def env_config(scenario: str, overrides: dict | None = None) -> sc.ScenarioConfig:
    """The scenario as a Gymnasium environment runs it (:func:`agent_config`), the
    actuator limit of :data:`ENV_LIMITS` where it has none."""
    config = agent_config(scenario, overrides)
    if config["noise_std"] > 0:
        raise ValueError(
            "noise_std: an environment's runs restart on their own clocks and do not carry "
            "a process-noise stream; use the sensor noise (noise_*) or a disturbance"
        )
    key, value = ENV_LIMITS.get(config.scenario.plant, (None, None))
    if key is not None and math.isinf(config[key]):
        config = config.with_overrides({key: value})
    return config


@dataclass(frozen=True)
class Interface:
    """A configured scenario's observation, action and reward (see the module docstring)."""

    config: sc.ScenarioConfig
    names: tuple[str, ...]  # the observation's entries (with units)
    low: np.ndarray
    high: np.ndarray
    limits: tuple[float, float]  # the actuator's range, control units
    output_index: int
    wrapped: bool  # the output is an angle wrapped to (-pi, pi]
    with_reference: bool  # the reference and time follow the state

    @classmethod
    def of(cls, config: sc.ScenarioConfig, spec) -> Interface:
        """The interface of ``config`` built as ``spec`` (:func:`smcsim.scenarios.build`)."""
        plant = spec.plant
        if spec.control_limits is None:
            raise ValueError(
                f"{config.name} has no actuator limit, and an action needs a range: set one "
                f"({ENV_LIMITS.get(config.scenario.plant, ('the limit',))[0]}=...)"
            )
        names = list(plant.state_names)
        wrapped = bool(getattr(plant, "wrap_output", False))
        low = np.full(len(names), -np.inf)
        high = np.full(len(names), np.inf)
        if wrapped:
            low[plant.output_index], high[plant.output_index] = -np.pi, np.pi
        with_reference = config.scenario.plant != "cartpole"
        if with_reference:
            unit = spec.output_units
            names += [f"reference_{unit}", f"reference_rate_{unit}_per_s"]
            names += [f"reference_accel_{unit}_per_s2", "time_s"]
            low = np.concatenate([low, [-np.inf] * 3, [0.0]])
            high = np.concatenate([high, [np.inf] * 3, [float(config["duration"])]])
        lo, hi = spec.control_limits
        return cls(
            config,
            tuple(names),
            low,
            high,
            (float(lo), float(hi)),
            plant.output_index,
            wrapped,
            with_reference,
        )

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def swingup(self) -> bool:
        return self.config.scenario.swingup_criteria

    def observe(
        self, t: np.ndarray, measured: np.ndarray, output: np.ndarray, ref: np.ndarray
    ) -> np.ndarray:
        """``(n, size)`` observations of measured states ``(n, nx)``, their output as the
        controllers read it ``(n,)``, the reference ``(n, 3)`` and the times ``(n,)``."""
        obs = np.array(measured, dtype=np.float64)
        obs[:, self.output_index] = output
        if self.with_reference:
            obs = np.concatenate([obs, ref, np.asarray(t, np.float64)[:, None]], axis=1)
        return obs

    def command(self, action, n: int) -> np.ndarray:
        """The actuator commands ``(n,)`` of actions ``(n, 1)`` or ``(n,)`` in ``[-1, 1]``
        (clipped); ``ValueError`` naming the shape or the non-finite value otherwise."""
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"an action must be numbers, got {action!r:.60}") from None
        if a.shape not in ((n, 1), (n,)) and not (n == 1 and a.shape in ((), (1,))):
            raise ValueError(
                f"an action must have shape ({n}, 1) or ({n},) (one number in [-1, 1] per "
                f"run), got {a.shape}"
            )
        a = a.reshape(n)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"an action holds a non-finite value (NaN or inf): {a[:4].tolist()}")
        a = np.clip(a, -1.0, 1.0)
        lo, hi = self.limits
        if lo == -hi:
            return a * hi
        return lo + (a + 1.0) / 2.0 * (hi - lo)

    def action_of(self, u: np.ndarray) -> np.ndarray:
        """The action that commands ``u`` (the inverse of :meth:`command` inside the range)."""
        lo, hi = self.limits
        if lo == -hi:
            return np.asarray(u, dtype=np.float64) / hi
        return 2.0 * (np.asarray(u, dtype=np.float64) - lo) / (hi - lo) - 1.0

    def rate(self, output: np.ndarray, error: np.ndarray) -> np.ndarray:
        """The reward per second of samples with ``output`` and ``error`` (``(n,)``):
        ``-1`` while a swing-up's pole is down, else ``-e^2``."""
        if self.swingup:
            return -(np.abs(wrap_angle(output)) > UP_ANGLE_RAD).astype(np.float64)
        return -(np.asarray(error, dtype=np.float64) ** 2)
