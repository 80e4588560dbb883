"""Gymnasium environments of the scenarios, with domain randomisation, and a vector
environment that steps all its plants in one engine call per control period.

Importing this module registers :data:`ENV_IDS` (``smcsim/CartPoleSwingUp-v0`` ...), so
``gymnasium.make("smcsim/CartPoleSwingUp-v0")`` and ``gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")`` work after ``import smcsim.adapters.gym``.
Observation, action and reward are :class:`smcsim.adapters.interface.Interface`'s.

Keyword arguments of both (``gymnasium.make(id, **kwargs)``):

- ``overrides``: scenario parameters as for ``--set`` (``plant="twin"`` for the analytic
  twin; a controller's parameters are refused: the agent is the controller);
- ``vary``: the plant each reset draws, in the ``--vary`` syntax of ``smcsim robust``
  (``"true_pole_mass=*0.7:1.3 delay_periods=0:1"``, a string or a list of them; a grid or
  list axis draws one of its values), or a named envelope of :data:`ENVELOPES`; every
  varied parameter must be one that varies per run (``smcsim list --params``). The draw
  comes from the environment's generator, seeded by ``reset(seed=)``, and is in
  ``info["draw"]``;
- ``render_mode`` (single environment): ``"rgb_array"`` (MuJoCo's renderer, which needs an
  OpenGL context: ``MUJOCO_GL=egl`` or ``osmesa`` on a headless machine) or ``"rerun"``
  (each episode logged to the Rerun recording ``rrd=PATH``, written when the environment
  closes).

``terminated`` is true when the run leaves its track or diverges, ``truncated`` at the
scenario's duration. ``info`` holds ``time_s`` and ``status`` each step and, when an
episode ends, ``success`` (the scenario's criterion; ``None`` where it is not judged) and
``metrics`` (:func:`smcsim.scenario_metrics` of the episode).

The vector environment (``num_envs`` runs of :class:`smcsim.adapters.episodes.Episodes`)
follows Gymnasium's next-step autoreset: a run that ended is reset by the next ``step``,
whose action for it is ignored, with reward 0. ``reset(seed=s)`` seeds run ``i`` with
``s + i``, as ``SyncVectorEnv`` seeds its environments, so its runs are those of single
environments reset with those seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from smcsim import scenarios as sc
from smcsim._validate import substeps
from smcsim.adapters.episodes import ENDED, RUNNING, TIME_UP, Episodes
from smcsim.adapters.interface import Interface, env_config
from smcsim.result import Status
from smcsim.study.envelopes import (
    BALANCE_ENVELOPE,
    CARTPOLE_ENVELOPE,
    CARTPOLE_SENSOR_NOISE,
    WIDE_CARTPOLE_ENVELOPE,
    WIDE_CARTPOLE_SENSOR_NOISE,
)
from smcsim.study.vary import Variation, parse_variation

__all__ = [
    "ENVELOPES",
    "ENV_IDS",
    "SmcsimEnv",
    "SmcsimVectorEnv",
    "make",
    "make_vec",
    "register",
]

ENV_IDS = {
    "smcsim/CartPoleSwingUp-v0": "cartpole-swingup",
    "smcsim/CartPoleBalance-v0": "cartpole-balance",
    "smcsim/CartPoleRig-v0": "cartpole-balance-rig",
    "smcsim/ConicalTank-v0": "tank-leak",
    "smcsim/VanDerPol-v0": "vdp-track",
}
# the studies' named envelopes (docs/robustness.md): the --vary specs and the sensor
# noise that goes with them
ENVELOPES = {
    "cartpole": (CARTPOLE_ENVELOPE, dict(CARTPOLE_SENSOR_NOISE)),
    "cartpole-wide": (WIDE_CARTPOLE_ENVELOPE, dict(WIDE_CARTPOLE_SENSOR_NOISE)),
    "balance": (BALANCE_ENVELOPE, {}),
}


def _variations(
    vary: str | Sequence[str] | None, config: sc.ScenarioConfig
) -> tuple[tuple[Variation, ...], sc.ScenarioConfig]:
    """``vary`` parsed against ``config``, and the config with a named envelope's noise."""
    if vary is None:
        return (), config
    if isinstance(vary, str):
        texts = vary.split()
    elif isinstance(vary, Sequence) and all(isinstance(v, str) for v in vary):
        texts = [t for v in vary for t in v.split()]
    else:
        raise ValueError(
            f"vary must be a string of name=spec items or a list of them, got {vary!r}"
        )
    specs: list[str] = []
    for text in texts:
        if text in ENVELOPES:
            envelope, noise = ENVELOPES[text]
            specs.extend(envelope)
            config = config.with_overrides(noise)
        elif "=" in text:
            specs.append(text)
        else:
            raise ValueError(
                f"vary: {text!r} is neither name=spec nor an envelope ({', '.join(ENVELOPES)})"
            )
    variations = tuple(parse_variation(text, config) for text in specs)
    names = [v.name for v in variations]
    if len(set(names)) != len(names):
        raise ValueError(f"vary: a parameter is varied twice ({', '.join(names)})")
    schema = config.scenario.schema()
    fixed = [v.name for v in variations if not schema[v.name].batchable]
    if fixed:
        raise ValueError(
            f"vary: {', '.join(fixed)} cannot vary per run in an environment; batchable "
            f"parameters: {', '.join(sorted(k for k, p in schema.items() if p.batchable))}"
        )
    return variations, config


def _draw(variations: tuple[Variation, ...], rng: np.random.Generator) -> dict[str, float]:
    """One plant of the envelope: uniform draws, and one value of each axis."""
    out: dict[str, float] = {}
    for v in variations:
        if v.is_axis:
            out[v.name] = v.values[int(rng.integers(len(v.values)))]
        elif v.integer:
            out[v.name] = int(rng.integers(int(v.low), int(v.high) + 1))
        else:
            out[v.name] = float(rng.uniform(v.low, v.high))
    return out


def _range(v: Variation) -> tuple[float, float]:
    """The values a variation draws lie in."""
    return (min(v.values), max(v.values)) if v.is_axis else (v.low, v.high)


def _capacity(variations: tuple[Variation, ...], config: sc.ScenarioConfig) -> int:
    """The most whole periods of delay a draw can give."""
    periods = [config["delay_periods"]]
    steps = [config["delay_steps"]]
    for v in variations:
        top = max(v.values) if v.is_axis else v.high
        if v.name == "delay_periods":
            periods.append(top)
        elif v.name == "delay_steps":
            steps.append(top)
    nsub = substeps(config["control_period"], config["physics_step"])
    return int(max(periods) + math.ceil(max(steps) / nsub) + 1)


class _Runs:
    """What the environment and the vector environment share: the scenario, its
    interface, the runs in flight and each run's generator."""

    def __init__(self, scenario: str, n: int, overrides: dict | None, vary) -> None:
        if overrides is not None and not isinstance(overrides, dict):
            raise ValueError(f"overrides must be a dict of scenario parameters, got {overrides!r}")
        config = env_config(scenario, overrides)
        self.variations, config = _variations(vary, config)
        self.config = config
        bounds = {v.name: _range(v) for v in self.variations}
        self.episodes = Episodes(config, n, bounds, capacity=_capacity(self.variations, config))
        self.interface = Interface.of(config, self.episodes.spec)
        self.rngs: list[np.random.Generator | None] = [None] * n

    def spaces(self) -> tuple[spaces.Box, spaces.Box]:
        ui = self.interface
        obs = spaces.Box(ui.low, ui.high, (ui.size,), dtype=np.float64)
        return obs, spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    def reset(self, ids: np.ndarray, seeds: Sequence[int | None]) -> list[dict[str, Any]]:
        """Start runs ``ids`` with new draws (``seeds``: a new generator each, ``None``
        keeps the run's own); their infos."""
        draws, rngs = {v.name: np.empty(ids.size) for v in self.variations}, []
        for j, (i, seed) in enumerate(zip(ids, seeds, strict=True)):
            if seed is not None or self.rngs[i] is None:
                self.rngs[i], _ = seeding.np_random(seed)
            rng = self.rngs[i]
            for key, value in _draw(self.variations, rng).items():
                draws[key][j] = value
            rngs.append(rng)
        self.episodes.restart(ids, draws, rngs)
        return [{"time_s": 0.0, "draw": self.episodes.drawn(int(i))} for i in ids]

    def observe(self) -> np.ndarray:
        ep = self.episodes
        xm, y, _, ref = ep.measure()
        return self.interface.observe(ep.time, xm, y, ref)

    def step(
        self, action, hold: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, Step]:
        """One period of the running runs but those of the mask ``hold``: rewards,
        terminated, truncated, and the period's infos."""
        ep, ui = self.episodes, self.interface
        n = ep.n
        running = ep.state == RUNNING
        if hold is not None:
            running &= ~hold
        k = ep.clock.copy()
        command = ui.command(action, n)
        state = ep.step(command, hold)
        rows = np.flatnonzero(running)
        reward = np.zeros(n)
        period = ep.period
        reward[rows] = ui.rate(ep.trace["output"][rows, k[rows]], ep.trace["error"][rows, k[rows]])
        reward[rows] *= period
        terminated = running & np.isin(state, list(ENDED))
        truncated = running & (state == TIME_UP)
        left = np.where(terminated, ep.nt - ep.clock, 0)
        reward += reward * left  # as if the run stayed where it ended
        status = np.array([str(Status.OK)] * n, dtype=object)
        for code, why in ENDED.items():
            status[state == code] = str(why)
        steps = {"time_s": ep.time.astype(np.float64), "status": status, "stepped": running}
        ends = {}
        for i in np.flatnonzero(terminated | truncated):
            metrics = sc.scenario_metrics(self.config, ep.result(int(i)))
            ends[int(i)] = {"success": metrics["success"], "metrics": metrics}
        return reward, terminated, truncated, Step(steps, ends)


class Step:
    """The infos of one period: ``steps`` (``time_s`` and ``status`` of every run, and
    which runs ``stepped``), ``ends`` (per run whose episode ended: ``success`` and
    ``metrics``)."""

    def __init__(self, steps: dict[str, np.ndarray], ends: dict[int, dict[str, Any]]) -> None:
        self.steps, self.ends = steps, ends

    def of(self, i: int) -> dict[str, Any]:
        """Run ``i``'s info."""
        info = {"time_s": float(self.steps["time_s"][i]), "status": self.steps["status"][i]}
        return {**info, **self.ends.get(i, {})}

    def batched(self, infos: dict[str, Any], add) -> dict[str, Any]:
        """Into a vector environment's ``infos``: the per-period keys as arrays with their
        masks (``_time_s``, ``_status``: the runs that stepped), then each end by
        ``add(infos, info, i)`` (Gymnasium's ``VectorEnv._add_info``)."""
        mask = self.steps["stepped"]
        for key in ("time_s", "status"):
            value = self.steps[key]
            if key in infos:  # a restarted run's reset info is there already
                infos[key] = np.where(mask, value, infos[key])
                infos["_" + key] = infos["_" + key] | mask
            else:
                infos[key], infos["_" + key] = value, mask.copy()
        for i, end in self.ends.items():
            infos = add(infos, end, i)
        return infos


class SmcsimEnv(gymnasium.Env):
    """One scenario as a Gymnasium environment (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "rerun"]}

    def __init__(
        self,
        scenario: str,
        *,
        overrides: dict | None = None,
        vary: str | Sequence[str] | None = None,
        render_mode: str | None = None,
        rrd: str | None = None,
        width: int | None = None,
        height: int | None = None,
    ) -> None:
        self._runs = _Runs(scenario, 1, overrides, vary)
        self.config = self._runs.config
        self.observation_space, self.action_space = self._runs.spaces()
        modes = self._render_modes()
        self.metadata = {
            "render_modes": modes,
            "render_fps": round(1.0 / self.config["control_period"]),
        }
        if render_mode is not None and render_mode not in modes:
            raise ValueError(
                f"render_mode {render_mode!r} for {self.config.name} "
                f"(plant={self.config['plant'] if 'plant' in self.config.values else '-'}); "
                f"render modes: {', '.join(modes)}"
            )
        if render_mode == "rerun" and not rrd:
            raise ValueError("render_mode='rerun' writes a recording: give rrd=PATH (.rrd)")
        if rrd and render_mode != "rerun":
            raise ValueError("rrd=PATH is the recording of render_mode='rerun'")
        if (width is not None or height is not None) and render_mode != "rgb_array":
            raise ValueError("width and height are the frames of render_mode='rgb_array'")
        size = []
        for name, value, default in (("height", height, 480), ("width", width, 640)):
            value = default if value is None else value
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 8192:
                raise ValueError(f"{name} must be a whole number of pixels in 1 .. 8192")
            size.append(value)
        self.render_mode = render_mode
        self._rrd, self._size = rrd, tuple(size)
        self._renderer = None
        self._recording = None
        self._episode = -1

    def _render_modes(self) -> list[str]:
        plant = self._runs.episodes.spec.plant
        return ["rgb_array", "rerun"] if hasattr(plant, "model") else ["rerun"]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options:
            raise ValueError(
                f"options: an environment of smcsim takes none (got {sorted(options)}); "
                "its plant is drawn from vary="
            )
        super().reset(seed=seed)
        runs = self._runs
        runs.rngs[0] = self.np_random
        self._log_episode()
        (info,) = runs.reset(np.array([0]), [None])
        self._episode += 1
        return runs.observe()[0], info

    def step(self, action):
        runs = self._runs
        if runs.episodes.state[0] != RUNNING:
            raise RuntimeError("the episode has ended: call reset() before step()")
        reward, terminated, truncated, step = runs.step(np.asarray(action).reshape(1, -1))
        obs = runs.observe()[0]
        return obs, float(reward[0]), bool(terminated[0]), bool(truncated[0]), step.of(0)

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode == "rgb_array":
            return self._frame()
        if self.render_mode == "rerun":
            self._log_episode()
        return None

    def _frame(self) -> np.ndarray:
        import mujoco

        model = self._runs.episodes.spec.plant.model
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(model, *self._size)
            except Exception as err:
                raise RuntimeError(
                    f"rgb_array needs an OpenGL context (MUJOCO_GL=egl or osmesa): {err}"
                ) from None
            self._data = mujoco.MjData(model)
            # the whole track from the side, level with the hinge
            camera = mujoco.MjvCamera()
            camera.lookat[:] = (0.0, 0.0, float(model.body("pole").pos[2]))
            camera.distance = 2.5 * max(1.0, float(model.jnt_range[model.joint("slider").id][1]))
            camera.azimuth, camera.elevation = 90.0, -10.0
            self._camera = camera
        x = self._runs.episodes.x[0]
        data = self._data
        data.qpos[model.joint("slider").qposadr[0]] = x[0]
        data.qpos[model.joint("hinge").qposadr[0]] = x[1]
        mujoco.mj_forward(model, data)
        self._renderer.update_scene(data, camera=self._camera)
        return self._renderer.render().copy()

    def _log_episode(self) -> None:
        """Log the current episode (if any sample) to the Rerun recording."""
        ep = self._runs.episodes
        if self.render_mode != "rerun" or self._episode < 0 or ep.valid(0) == 0:
            return
        from smcsim.viz import log_run
        from smcsim.viz.sinks import open_recording

        if self._recording is None:
            self._recording = open_recording(rrd=self._rrd)
        model = getattr(ep.spec.plant, "model", None)
        log_run(self._recording.stream, ep.result(0), label=f"episode-{self._episode}", model=model)

    def close(self) -> None:
        if self._recording is not None:
            self._log_episode()
            self._recording.close(ok=True)
            self._recording = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


class SmcsimVectorEnv(VectorEnv):
    """``num_envs`` runs of one scenario stepped together (see the module docstring)."""

    def __init__(
        self,
        num_envs: int,
        scenario: str,
        *,
        overrides: dict | None = None,
        vary: str | Sequence[str] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError("a vector environment renders nothing; render a single one")
        self._runs = _Runs(scenario, num_envs, overrides, vary)
        self.config = self._runs.config
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = self._runs.spaces()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
        self.render_mode = None
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be an int or {n} seeds, got {len(seeds)}")
        mask = np.ones(n, dtype=bool)
        unknown = sorted(set(options or {}) - {"reset_mask"})
        if unknown:
            raise ValueError(
                f"options: the vector environment takes reset_mask only, got {unknown}"
            )
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array ({n},) with a True")
        ids = np.flatnonzero(mask)
        infos: dict[str, Any] = {}
        for i, info in zip(ids, self._runs.reset(ids, [seeds[i] for i in ids]), strict=True):
            infos = self._add_info(infos, info, int(i))
        self._autoreset[ids] = False
        return self._runs.observe(), infos

    def step(self, actions):
        runs = self._runs
        n = self.num_envs
        restart = np.flatnonzero(self._autoreset)
        infos: dict[str, Any] = {}
        if restart.size:
            for i, info in zip(restart, runs.reset(restart, [None] * restart.size), strict=True):
                infos = self._add_info(infos, info, int(i))
        action = np.asarray(actions, dtype=np.float64)
        if action.shape not in ((n, 1), (n,)):
            raise ValueError(f"actions must have shape ({n}, 1), got {action.shape}")
        hold = self._autoreset.copy() if restart.size else None
        reward, terminated, truncated, step = runs.step(action.reshape(n, 1), hold)
        infos = step.batched(infos, self._add_info)
        self._autoreset = terminated | truncated
        return runs.observe(), reward, terminated, truncated, infos


def _check_id(env_id: object) -> None:
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown environment id {env_id!r}; ids: {', '.join(ENV_IDS)}")


def make(env_id: str, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(env_id, **kwargs)`` for an id of :data:`ENV_IDS`; ``ValueError``
    listing the ids for any other (Gymnasium raises its own error type)."""
    _check_id(env_id)
    return gymnasium.make(env_id, **kwargs)


def make_vec(env_id: str, num_envs: int, **kwargs: Any) -> VectorEnv:
    """The vector environment of ``env_id`` (``gymnasium.make_vec`` with
    ``vectorization_mode="vector_entry_point"``): ``num_envs`` runs in one engine call per
    control period."""
    _check_id(env_id)
    return gymnasium.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
    )


def register() -> None:
    """Register :data:`ENV_IDS` with Gymnasium (done on import; again is a no-op)."""
    for env_id, scenario in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            env_id,
            entry_point="smcsim.adapters.gym:SmcsimEnv",
            vector_entry_point="smcsim.adapters.gym:SmcsimVectorEnv",
            kwargs={"scenario": scenario},
        )


register()
