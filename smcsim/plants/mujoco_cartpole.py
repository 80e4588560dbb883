"""The "true" cart-pole: the MJCF model stepped in MuJoCo with :class:`mujoco.batch.Batch`.

Each control period is one ``Batch.rollout`` call: the control is held (zero-order hold)
and the disturbance enters as ``qfrc_applied`` per physics sub-step, so no Python runs per
run per physics step. Disturbance channels (:data:`smcsim.plants.cartpole.CHANNELS`):

- ``pole``: hinge torque ``tau = d D(theta) / (M + m)``, exactly ``Delta theta'' = d`` in the
  nominal model (the paper's eq. 4 channel), ``d`` in rad/s^2;
- ``cart``: force ``d`` (N) on the cart;
- ``tip``: horizontal force ``d`` (N) at the pole tip, as generalised forces
  ``(d, d L cos theta)`` with ``L`` the hinge-to-tip distance.

``D(theta)`` and ``cos theta`` are taken at the start of the control period.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco.batch import Batch, SimulationError

from smcsim._validate import select_rows
from smcsim.plants.cartpole import CHANNELS, CartPoleParams, channel_gains, wrap_angle
from smcsim.plants.mjcf import read_cartpole, tip_length
from smcsim.plants.mujoco_fields import JOINT_MOTOR_FIELDS, JointMotor

__all__ = ["JOINT_MOTOR_FIELDS", "JointMotor", "MujocoCartPole"]
_SPEC = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED)


@dataclass(frozen=True)
class MujocoCartPole:
    """A compiled cart-pole model with joints ``slider`` and ``hinge`` and one motor.

    ``params`` (optional) overrides the model's masses, inertia, centre of mass and gravity
    per run (the "true" plant of a mismatch study), ``joints`` its joints' damping and
    friction and the motor; ``None`` keeps the model's own.
    State ``(n, 4)``: cart position (m), pole angle (rad), their velocities.
    """

    model: mujoco.MjModel
    params: CartPoleParams | None = None
    joints: JointMotor | None = None
    channel: str = "pole"
    nthread: int = 0
    hold_shortcut: bool = True  # a period without disturbance steps with Batch.step
    wrap_output: bool = False  # report theta wrapped to (-pi, pi] (swing-up)

    state_names = ("cart_position_m", "theta_rad", "cart_velocity_mps", "theta_dot_radps")
    output_index = 1
    velocity_index = 3
    kernel = None  # stepped by MuJoCo, never in a compiled whole loop

    def __post_init__(self) -> None:
        if self.channel not in CHANNELS:
            raise ValueError(
                f"dist_channel must be one of {', '.join(CHANNELS)}, got {self.channel!r}"
            )
        geometry = read_cartpole(self.model)  # ValueError unless it is a cart-pole
        natural = geometry.angle_sign == 1.0 and geometry.angle_offset == 0.0
        if not natural or geometry.track_center != 0.0:
            raise ValueError(
                "MujocoCartPole needs theta = qpos of the hinge from upright and the track "
                "centred at 0; wrap other models with smcsim.make_policy"
            )
        for name in ("slider", "hinge"):
            if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name) < 0:
                raise ValueError(f"the cart-pole model needs a joint named {name!r}")
        if self.model.nu != 1:
            raise ValueError(f"the cart-pole model needs exactly one actuator, has {self.model.nu}")

    def row_params(self, n: int, h: float) -> np.ndarray:
        raise TypeError("the MuJoCo cart-pole has no compiled kernel")

    def output(self, x: np.ndarray) -> np.ndarray:
        """The measured output: ``theta`` (rad), wrapped if ``wrap_output``."""
        theta = x[:, 1]
        return wrap_angle(theta) if self.wrap_output else theta

    def effective_params(self) -> CartPoleParams:
        """The physical parameters the simulation runs with (model's, or ``params``)."""
        if self.params is not None:
            return self.params
        return read_cartpole(self.model).params

    def start(self, x0: np.ndarray, physics_step: float) -> _Stepper:
        if abs(physics_step - self.model.opt.timestep) > 1e-12:
            raise ValueError(
                f"physics_step {physics_step} s differs from the model's timestep "
                f"{self.model.opt.timestep} s"
            )
        return _Stepper(self, x0)


class _Stepper:
    """One batch of simulations in flight."""

    def __init__(self, plant: MujocoCartPole, x0: np.ndarray) -> None:
        model = plant.model
        n = x0.shape[0]
        self.plant = plant
        self.n = n
        nthread = plant.nthread or min(n, os.cpu_count() or 1)
        self.batch = Batch(model, n, nthread=nthread)
        self.slider = model.joint("slider")
        self.hinge = model.joint("hinge")
        self.qpos_slider = int(self.slider.qposadr[0])
        self.qpos_hinge = int(self.hinge.qposadr[0])
        self.dof_slider = int(self.slider.dofadr[0])
        self.dof_hinge = int(self.hinge.dofadr[0])
        params = plant.effective_params()
        self.params = params
        if plant.params is not None:
            self._apply_params(params)
        if plant.joints is not None:
            plant.joints.apply(self.batch, model, n)
        self.tip_length = tip_length(model, params)
        qpos = self.batch.bind("qpos")
        qvel = self.batch.bind("qvel")
        qpos[:, self.qpos_slider] = x0[:, 0]
        qpos[:, self.qpos_hinge] = x0[:, 1]
        qvel[:, self.dof_slider] = x0[:, 2]
        qvel[:, self.dof_hinge] = x0[:, 3]
        self.batch.forward()
        self._qpos, self._qvel = qpos, qvel
        self._qidx = np.array([self.qpos_slider, self.qpos_hinge])
        self._vidx = np.array([self.dof_slider, self.dof_hinge])
        self._natural_order = (
            model.nq == 2 and model.nv == 2 and list(self._qidx) == [0, 1] == list(self._vidx)
        )
        self._slider_col = model.nu + self.dof_slider
        self._hinge_col = model.nu + self.dof_hinge
        self._control = np.zeros((n, 0, model.nu + model.nv))
        self._time = self.batch.bind("time")
        self.timestep = float(model.opt.timestep)
        self._ctrl = self.batch.bind("ctrl")
        self._qfrc = self.batch.bind("qfrc_applied")
        self._qfrc_dirty = True
        self._picked: tuple[np.ndarray, CartPoleParams] | None = None

    def _apply_params(self, p: CartPoleParams, ids: np.ndarray | None = None) -> None:
        """Write ``p`` into simulations ``ids`` (``None``: all)."""
        model, b = self.plant.model, self.batch
        rows = slice(None) if ids is None else ids
        n = self.n if ids is None else len(ids)
        cart, pole = model.body("cart").id, model.body("pole").id
        mass = b.expand("body_mass")
        mass[rows, cart] = p.cart_mass
        mass[rows, pole] = p.pole_mass
        inertia = b.expand("body_inertia")
        inertia[rows, pole, :] = np.broadcast_to(p.pole_inertia, (n,))[:, None]
        ipos = b.expand("body_ipos")
        direction = model.body_ipos[pole] / max(np.linalg.norm(model.body_ipos[pole]), 1e-12)
        ipos[rows, pole, :] = np.broadcast_to(p.pole_com, (n,))[:, None] * direction[None, :]
        gravity = b.expand("opt.gravity")
        gravity[rows, 2] = -np.broadcast_to(p.gravity, (n,))
        b.set_const(ids)

    def reconfigure(self, ids: np.ndarray, plant: MujocoCartPole) -> None:
        """Simulations ``ids`` step with the masses, joints and motor of ``plant`` (a plant
        of ``len(ids)`` runs, the others' values untouched) from now on."""
        if (plant.params is None) != (self.plant.params is None) or (plant.joints is None) != (
            self.plant.joints is None
        ):
            raise ValueError("reconfigure needs a plant that varies the same model fields")
        model = self.plant.model
        if plant.model.nq != model.nq or plant.model.nv != model.nv:
            raise ValueError("reconfigure needs a model of the same layout")
        ids = np.asarray(ids, dtype=np.int64)
        new = plant.effective_params()
        if plant.params is not None:
            self._apply_params(new, ids)
        if plant.joints is not None:
            plant.joints.apply(self.batch, model, ids.size, rows=ids)
        merged = {}
        for name in CartPoleParams.__dataclass_fields__:
            column = np.broadcast_to(np.asarray(getattr(self.params, name), float), (self.n,))
            column = column.copy()
            column[ids] = np.broadcast_to(np.asarray(getattr(new, name), float), (ids.size,))
            merged[name] = column
        self.params = CartPoleParams(**merged)
        self.tip_length = tip_length(model, self.params)
        self._picked = None

    def place(self, ids: np.ndarray, x: np.ndarray) -> None:
        """Start simulations ``ids`` afresh (MuJoCo's reset: clock 0, no command, no force)
        at states ``x (m, 4)``."""
        ids = np.asarray(ids, dtype=np.int64)
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[ids, self.qpos_slider] = x[:, 0]
        self._qpos[ids, self.qpos_hinge] = x[:, 1]
        self._qvel[ids, self.dof_slider] = x[:, 2]
        self._qvel[ids, self.dof_hinge] = x[:, 3]
        self.batch.forward(ids)

    def state(self, ids: np.ndarray | None = None) -> np.ndarray:
        q, v = self._qpos, self._qvel
        if ids is not None:
            q, v = q[ids], v[ids]
        if self._natural_order:  # qpos = (x, theta), qvel = (x', theta'): no gather
            return np.concatenate((q, v), axis=1)
        return np.concatenate((q[:, self._qidx], v[:, self._vidx]), axis=1)

    def advance(
        self, ids: np.ndarray | None, x: np.ndarray, u: np.ndarray, d: np.ndarray, k0: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Run ``d.shape[1]`` physics steps for runs ``ids`` (``None``: all) with ``ctrl = u``
        (``(m,)`` held, or ``(m, nsub)`` per step).

        ``k0``: the physics step the runs start at (one for all, or ``(m,)`` clocks).
        Returns the new states ``(m, 4)`` and a ``(m,)`` flag of runs MuJoCo gave up on
        (a warning such as a bad ``qacc`` or an error).
        """
        m, nsub = d.shape
        if self.plant.hold_shortcut and u.ndim == 1 and not d.any():
            return self._advance_undisturbed(ids, u, nsub, k0)
        self._qfrc_dirty = True
        control = self._buffer(m, nsub)
        control[:, :, 0] = u if u.ndim == 2 else u[:, None]
        slider, hinge = channel_gains(self.plant.channel, self._rows(ids), x[:, 1], self.tip_length)
        control[:, :, self._slider_col] = d * slider[:, None]
        control[:, :, self._hinge_col] = d * hinge[:, None]
        return self._run(
            ids,
            lambda: self.batch.rollout(nsub, control, control_spec=_SPEC, record=(), ids=ids),
            k0 + nsub,
        )

    def _rows(self, ids: np.ndarray | None) -> CartPoleParams:
        """The true parameters of runs ``ids``, selected again only when the live runs
        change (runs end rarely; a selection validates every field)."""
        if ids is None:
            return self.params
        if self._picked is None or not np.array_equal(self._picked[0], ids):
            self._picked = (ids.copy(), select_rows(self.params, ids))
        return self._picked[1]

    def _advance_undisturbed(
        self, ids: np.ndarray | None, u: np.ndarray, nsub: int, k0: int
    ) -> tuple[np.ndarray, np.ndarray]:
        # same mj_step calls as the rollout path, without building per-substep inputs
        if self._qfrc_dirty:
            self._qfrc[:] = 0.0
            self._qfrc_dirty = False
        if ids is None:
            self._ctrl[:, 0] = u
        else:
            self._ctrl[ids, 0] = u
        return self._run(ids, lambda: self.batch.step(ids, nstep=nsub), k0 + nsub)

    def _run(self, ids: np.ndarray | None, call, end_step: int) -> tuple[np.ndarray, np.ndarray]:
        m = self.n if ids is None else len(ids)
        failed = np.zeros(m, dtype=bool)
        try:
            call()
        except SimulationError as err:
            sel = np.arange(self.n) if ids is None else ids
            failed |= np.isin(sel, err.ids)
        # MuJoCo answers a bad qacc, qpos or qvel by resetting that simulation (time back to
        # 0) after a warning; a simulation whose clock is behind was reset, so it diverged
        time = self._time if ids is None else self._time[ids]
        failed |= np.abs(time - end_step * self.timestep) > 0.5 * self.timestep
        return self.state(ids), failed

    def _buffer(self, m: int, nsub: int) -> np.ndarray:
        buf = self._control
        if buf.shape[0] != m or buf.shape[1] != nsub:
            model = self.plant.model
            buf = self._control = np.zeros((m, nsub, model.nu + model.nv))
        return buf
