"""The cart-pole scenarios as ``dm_env`` environments on ``dm_control.rl.control``.

``load("cartpole-swingup")`` and ``load("cartpole-balance")`` build our MJCF with the
scenario's track and force limits and return a :class:`dm_control.rl.control.Environment`
whose control step is the scenario's control period and whose time limit is its duration.

Observations (dm_control style): ``position = [x, cos theta, sin theta]`` (m, -, -) and
``velocity = [x', theta']`` (m/s, rad/s). The action is the motor's ``ctrl`` (N here),
bounded by the force limit. An environment needs a bounded action: where the scenario
has no force limit (``cartpole-balance``, as in the paper) the environment uses
:data:`DEFAULT_FORCE_LIMIT` unless ``overrides`` sets one.

Reward per step, in [0, 1] (the dm_control cart-pole's smooth reward, with the scenario's
limits): ``upright * centered * small_control * small_velocity`` with
``upright = (cos theta + 1) / 2``, ``centered = (1 + tol(x, margin=track or 2 m)) / 2``,
``small_control = (4 + tol(u, margin=force limit or 10 N, quadratic)) / 5`` and
``small_velocity = (1 + tol(theta', margin=5 rad/s)) / 2`` (``tol`` is
``dm_control.utils.rewards.tolerance`` with bounds 0). An episode ends early (discount 0)
when the cart reaches the end of a finite track.

Every scenario parameter ``overrides`` sets reaches the environment or is refused:

- the simulated cart-pole is the scenario's true plant, the same model the batched
  engine steps: masses, inertia and centre of mass (``true_*``, else the model's
  ``cart_mass`` ...), joint damping and Coulomb friction, the motor's gain, its force
  limit (``true_force_limit``; the action spec stays at ``force_limit``, the limit the
  agent is told, and actions are clipped to it) and the track (``true_track_limit`` is
  where the slider stops and the episode ends);
- the loop: ``delay_periods`` and ``delay_steps`` hold each action back that many
  physics steps (the motor gets 0 before the first one arrives), and the sensor noise
  ``noise_x``, ``noise_theta``, ``noise_x_dot``, ``noise_theta_dot`` is added to the
  observation (drawn from the task's random state), never to the physics;
- the scenario's disturbance enters as in the batched engine, held over each control
  step; ``transient``, ``chatter_hz``, ``success_tol`` and ``success_window`` stay on
  ``env.task.config`` for :func:`smcsim.scenario_metrics` of a :func:`rollout`;
- ``plant``: an environment steps the MuJoCo model through dm_control, so only
  ``mujoco`` is accepted (the analytic twin, ``twin``, runs in the batched engine);
- a controller's gains and options (``kp`` ... ``pid_kd``, ``lqr_*``, ``reaching_law``,
  ``switching``, ``anti_windup``, ``balance_law``, ``balance_design``, ``delay_comp``,
  ``swing_*``, the swing-up's ``swingup_mode`` and its planner's settings) are refused:
  the agent is the controller (:func:`smcsim.make_policy` builds one of ours for the
  environment).

Rendering is not needed: unless ``MUJOCO_GL`` is set or a display is present, it is set
to ``disable`` before dm_control is imported, so nothing opens a window.
"""

from __future__ import annotations

import collections
import math
import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "disable"

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper as dm_wrapper
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import rewards

from smcsim import scenarios as sc
from smcsim._validate import (
    check_callable,
    check_kind,
    check_mapping,
    check_whole,
    select_rows,
    substeps,
)
from smcsim.adapters.interface import ENV_LIMITS, agent_config, controller_keys
from smcsim.plants.cartpole import TRACK_MARGIN_M, CartPoleParams, channel_gains
from smcsim.plants.mjcf import tip_length
from smcsim.result import SimResult, Status

__all__ = ["ENVIRONMENTS", "CartPoleTask", "LoopPhysics", "controller_keys", "load", "rollout"]

ENVIRONMENTS = ("cartpole-swingup", "cartpole-balance")
DEFAULT_FORCE_LIMIT = ENV_LIMITS["cartpole"][1]  # N, where the scenario has none
_PARAM_FIELDS = ("cart_mass", "pole_mass", "pole_inertia", "pole_com", "gravity", "hinge_damping")
SENSOR_NOISE_KEYS = ("noise_x", "noise_theta", "noise_x_dot", "noise_theta_dot")


class LoopPhysics(dm_mujoco.Physics):
    """The cart-pole's physics with the loop's delay: an action given at physics step
    ``j`` drives the motor from step ``j + delay`` on (``delay`` whole physics steps).
    ``received`` sums the motor's ``ctrl`` over the physics steps taken (what it got)."""

    delay = 0

    def reset_commands(self) -> None:
        self._queue: collections.deque = collections.deque()
        self._steps = 0
        self.data.ctrl[:] = 0.0
        self.received = np.zeros(self.model.nu)

    def command(self, action: np.ndarray) -> None:
        """Send ``action`` to the motor; it arrives after ``delay`` physics steps."""
        self._queue.append((self._steps + self.delay, np.array(action, dtype=np.float64)))

    def step(self, nstep: int = 1) -> None:
        for _ in range(nstep):
            while self._queue and self._queue[0][0] <= self._steps:
                self.data.ctrl[:] = self._queue.popleft()[1]
            self.received += self.data.ctrl
            super().step(1)
            self._steps += 1


class CartPoleTask(base.Task):
    """A scenario's initial state, disturbance, reward and termination."""

    def __init__(
        self,
        config: sc.ScenarioConfig,
        *,
        plant: CartPoleParams,
        init_noise: float,
        end_of_track: float | None = None,
        random=None,
    ) -> None:
        sc.check_config(config)
        super().__init__(random=random)
        self.config = config
        self.plant = plant  # the simulated cart-pole's parameters (pole-channel torque)
        self.init_noise = init_noise
        self._disturbance = sc.disturbance_of(config.values)
        self._step = 0
        v = config.values
        self._force_limit = v["force_limit"]  # finite: load() gives one where there is none
        self._force_margin = v["force_limit"] if math.isfinite(v["force_limit"]) else 10.0
        self._track = v["track_limit"] if math.isfinite(v["track_limit"]) else None
        self._end_of_track = end_of_track  # where the true slider stops (m)
        self._nsub = substeps(v["control_period"], v["physics_step"])
        # sensor noise std per observed state (x, theta, x', theta')
        self.sensor_noise = np.array([v[k] for k in SENSOR_NOISE_KEYS], dtype=np.float64)

    def action_spec(self, physics):
        """The motor's force (N), bounded by ``force_limit``: the limit the agent is told,
        whatever the true motor's (``true_force_limit``)."""
        spec = dm_mujoco.action_spec(physics)
        limit = np.full(spec.shape, self._force_limit)
        return spec.replace(minimum=-limit, maximum=limit)

    def initialize_episode(self, physics) -> None:
        v = self.config.values
        noise = self.init_noise * self.random.randn(4)
        physics.named.data.qpos["slider"] = v["x0"] + noise[0]
        physics.named.data.qpos["hinge"] = v["theta0"] + noise[1]
        physics.named.data.qvel["slider"] = v["x_dot0"] + noise[2]
        physics.named.data.qvel["hinge"] = v["theta_dot0"] + noise[3]
        physics.reset_commands()
        self._disturbance.reset(1)
        self._step = 0
        super().initialize_episode(physics)

    def before_step(self, action, physics) -> None:
        shape = physics.data.ctrl.shape
        try:
            action = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"action must be an array of numbers, got {action!r:.60}") from None
        if action.size != int(np.prod(shape)):
            raise ValueError(
                f"action must have shape {shape} (the motor's force, N), got {action.shape}"
            )
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action holds a non-finite value (NaN or inf): {action.tolist()}")
        action = action.reshape(shape)
        physics.command(np.clip(action, -self._force_limit, self._force_limit))
        d = float(
            self._disturbance.means(
                self._step * self._nsub, physics.timestep(), self._nsub, 1
            ).mean()
        )
        self._step += 1
        v = self.config.values
        physics.data.qfrc_applied[:] = 0.0
        theta = physics.named.data.qpos["hinge"][0]
        tip = tip_length(physics.model.ptr, self.plant)
        slider, hinge = channel_gains(v["dist_channel"], self.plant, theta, tip)
        physics.named.data.qfrc_applied["slider"] = d * slider
        physics.named.data.qfrc_applied["hinge"] = d * hinge

    def get_observation(self, physics) -> collections.OrderedDict:
        """What the agent measures: the state with the sensor noise added."""
        x = physics.named.data.qpos["slider"][0]
        theta = physics.named.data.qpos["hinge"][0]
        rates = np.array(
            [physics.named.data.qvel["slider"][0], physics.named.data.qvel["hinge"][0]]
        )
        if self.sensor_noise.any():
            noise = self.sensor_noise * self.random.randn(4)
            x, theta, rates = x + noise[0], theta + noise[1], rates + noise[2:]
        return collections.OrderedDict(
            position=np.array([x, np.cos(theta), np.sin(theta)]),
            velocity=rates,
        )

    def get_reward(self, physics) -> float:
        theta = physics.named.data.qpos["hinge"][0]
        x = physics.named.data.qpos["slider"][0]
        upright = (np.cos(theta) + 1) / 2
        centered = (1 + rewards.tolerance(x, margin=self._track or 2.0)) / 2
        u = physics.data.ctrl[0]
        small_control = (
            4
            + rewards.tolerance(
                u, margin=self._force_margin, value_at_margin=0, sigmoid="quadratic"
            )
        ) / 5
        small_velocity = (1 + rewards.tolerance(physics.named.data.qvel["hinge"][0], margin=5)) / 2
        return float(upright * centered * small_control * small_velocity)

    def get_termination(self, physics):
        end = self._end_of_track
        if end is not None and abs(physics.named.data.qpos["slider"][0]) >= end - TRACK_MARGIN_M:
            return 0.0
        return None


def load(
    name: str,
    *,
    seed: int | None = None,
    init_noise: float = 0.01,
    overrides: dict | None = None,
) -> control.Environment:
    """A ``dm_env`` environment for a cart-pole scenario (one of :data:`ENVIRONMENTS`).

    ``seed`` fixes the task's random state (resets repeat); ``init_noise`` is the std of the
    perturbation of each initial state component (m, rad, m/s, rad/s); ``overrides`` are
    scenario parameters as for ``--set``.
    """
    if name not in ENVIRONMENTS:
        raise ValueError(f"unknown environment {name!r}; environments: {', '.join(ENVIRONMENTS)}")
    check_kind(init_noise, "init_noise", int | float | np.floating, "a number (std)")
    if not init_noise >= 0:
        raise ValueError(f"init_noise must be >= 0, got {init_noise}")
    if overrides is not None:
        check_mapping(overrides, "overrides", "scenario parameter names to values")
    if seed is not None:
        check_whole(seed, "seed", 0, 2**32 - 1)
    config = agent_config(name, overrides)
    if config["plant"] != "mujoco":
        raise ValueError(
            f"plant={config['plant']}: an environment steps the MuJoCo model (dm_control); "
            "the twin runs in the batched engine (smcsim.run, studies, tuning)"
        )
    if math.isinf(config["force_limit"]):
        config = config.with_overrides({"force_limit": DEFAULT_FORCE_LIMIT})
    v = config.values
    sim = sc.build(config, "pid").spec  # the scenario's one builder: truth, limits, loop
    truth = select_rows(sim.plant.effective_params(), np.array([0]))
    truth = CartPoleParams(*(float(np.ravel(getattr(truth, f))[0]) for f in _PARAM_FIELDS))
    # the engine's own per-run writes (masses, joints, motor, limits) into a batch of one
    model = sim.plant.start(sim.x0[:1], sim.physics_step).batch.get_model(0)
    physics = LoopPhysics.from_model(dm_wrapper.MjModel(model))
    physics.delay = 0 if sim.delay is None else int(sim.delay[0])
    end = sim.track_limit if sim.true_track_limit is None else float(sim.true_track_limit[0])
    task = CartPoleTask(config, plant=truth, init_noise=init_noise, end_of_track=end, random=seed)
    return control.Environment(
        physics, task, time_limit=v["duration"], control_timestep=v["control_period"]
    )


def rollout(env: control.Environment, act) -> SimResult:
    """Run one episode with ``act(time_step) -> action``; the trace as a :class:`SimResult`.

    The result feeds :func:`smcsim.sim.metrics.compute_metrics` and
    :func:`smcsim.sim.metrics.swingup_metrics`, so an agent and our controllers are scored alike.
    """
    if not isinstance(env, control.Environment):
        raise TypeError(f"env must be an environment of envs.load, got {type(env).__name__}")
    check_callable(act, "act")
    physics = env.physics
    spec = env.action_spec()
    times, states, forces, received = [], [], [], []
    step = env.reset()
    status = Status.OK
    while not step.last():
        qpos, qvel = physics.data.qpos, physics.data.qvel
        times.append(physics.data.time)
        states.append([qpos[0], qpos[1], qvel[0], qvel[1]])
        action = np.asarray(act(step), dtype=np.float64).reshape(spec.shape)
        forces.append(float(np.clip(action, spec.minimum, spec.maximum)[0]))
        before = float(physics.received[0])
        steps = physics._steps
        step = env.step(action)
        received.append((float(physics.received[0]) - before) / max(1, physics._steps - steps))
        if step.last() and step.discount == 0.0:
            status = Status.LEFT_TRACK
    state = np.asarray(states)[None]
    theta = state[..., 1]
    force = np.asarray(forces)[None]
    # what the motor received over each period: the delayed command (0 until it arrives)
    applied = np.asarray(received)[None]
    v = env.task.config.values
    limit = v["force_limit"]
    nan = np.full_like(theta, np.nan)
    return SimResult(
        time=np.asarray(times),
        state=state,
        output=theta,
        reference=np.zeros_like(theta),
        error=-theta,
        sliding=nan,
        control=force,
        control_eq=force,
        control_sw=np.zeros_like(force),
        applied=applied,
        disturbance=np.zeros_like(force),
        error_rate=-state[..., 3],
        mode=np.zeros(theta.shape, np.int8),
        status=(status,),
        valid_samples=np.array([theta.shape[1]]),
        control_period=v["control_period"],
        physics_step=v["physics_step"],
        state_names=("cart_position_m", "theta_rad", "cart_velocity_mps", "theta_dot_radps"),
        boundary_layer=np.array([np.nan]),
        control_limits=(-limit, limit) if math.isfinite(limit) else None,
        track_limit=v["track_limit"] if math.isfinite(v["track_limit"]) else None,
        output_units="rad",
        control_units="N",
        meta={"scenario": env.task.config.name},
    )
