"""Controllers for any MuJoCo cart-pole: :func:`make_policy`.

The adapter reads every physical parameter from the compiled model (no XML parsing):
cart and pole masses, the pole's inertia about its centre of mass about the hinge axis
and its centre-of-mass distance, gravity, joint damping and armature, the actuator's
gear, gain and ranges, and the slider range. It maps the model's coordinates to the
controllers' convention (``theta`` from upright, positive tipping the pole towards the
slider's +axis): a hinge defined the other way round flips the sign, a pole that hangs
at ``qpos = 0`` shifts the angle by ``pi``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from smcsim.controllers import CONTROLLERS, build_controller
from smcsim.plants.cartpole import CartPoleNominal, CartPoleParams
from smcsim.swingup import SwingUpController, SwingUpGains, wrap_angle

__all__ = [
    "PAPER_GAINS",
    "CartPoleGeometry",
    "Policy",
    "make_policy",
    "read_cartpole",
    "run_policy",
]

PAPER_GAINS: dict[str, float] = {
    "kp": 105.0, "ki": 4.0, "kd": 0.8, "k": 35.0, "ksc": 1.5, "alpha": 0.5, "phi": 0.5,
    "lam": 10.0, "pid_kp": 40.0, "pid_ki": 10.0, "pid_kd": 4.0,
}  # fmt: skip
# k = 35 turns the saturated law into a growing relay oscillation under a 10 N limit
SWINGUP_BALANCE_GAINS: dict[str, float] = {**PAPER_GAINS, "k": 5.0}


@dataclass(frozen=True)
class CartPoleGeometry:
    """What a controller needs to know about a MuJoCo cart-pole, in SI units."""

    params: CartPoleParams
    slider_damping: float
    slider_qpos: int
    slider_dof: int
    hinge_qpos: int
    hinge_dof: int
    angle_sign: float  # theta = angle_sign * q_hinge + angle_offset
    angle_offset: float
    actuator: int
    newton_per_ctrl: float  # force along the slider per unit of ctrl
    ctrl_range: tuple[float, float] | None
    force_limit: float | None  # symmetric bound on |F| (N), None if unlimited
    track_center: float
    track_limit: float | None  # half length of the slider range (m), None if unlimited
    timestep: float
    nu: int

    def to_state(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """``(n, 4)``: cart position from the track centre, theta, their rates."""
        qpos, qvel = np.atleast_2d(qpos), np.atleast_2d(qvel)
        return np.stack([
            qpos[:, self.slider_qpos] - self.track_center,
            self.angle_sign * qpos[:, self.hinge_qpos] + self.angle_offset,
            qvel[:, self.slider_dof],
            self.angle_sign * qvel[:, self.hinge_dof],
        ], axis=1)  # fmt: skip


def _joint_id(model: mujoco.MjModel, name: str, kind: mujoco.mjtJoint, role: str) -> int:
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if jid < 0:
        names = [model.joint(i).name for i in range(model.njnt)]
        raise ValueError(f"{role}: no joint named {name!r} in the model; joints: {names}")
    if model.jnt_type[jid] != kind:
        want = "slide" if kind == mujoco.mjtJoint.mjJNT_SLIDE else "hinge"
        raise ValueError(f"{role}: joint {name!r} must be a {want} joint")
    return jid


def _descends(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return ancestor == 0


def read_cartpole(
    model: mujoco.MjModel, *, slider: str = "slider", hinge: str = "hinge",
    actuator: str | None = None,
) -> CartPoleGeometry:  # fmt: skip
    """Read a cart-pole's parameters from a compiled model; ``ValueError`` if it is not one."""
    if not isinstance(model, mujoco.MjModel):
        raise ValueError(f"model must be a compiled mujoco.MjModel, got {type(model).__name__}")
    sid = _joint_id(model, slider, mujoco.mjtJoint.mjJNT_SLIDE, "slider")
    hid = _joint_id(model, hinge, mujoco.mjtJoint.mjJNT_HINGE, "hinge")
    cart_body, pole_body = int(model.jnt_bodyid[sid]), int(model.jnt_bodyid[hid])
    if pole_body == cart_body or not _descends(model, pole_body, cart_body):
        raise ValueError(f"hinge {hinge!r} must sit on a body carried by slider {slider!r}")
    # summed from body_mass, so that a model edited after compiling is read as it is
    pole_mass = sum(
        float(model.body_mass[b]) for b in range(model.nbody) if _descends(model, b, pole_body)
    )
    cart_mass = (
        sum(float(model.body_mass[b]) for b in range(model.nbody) if _descends(model, b, cart_body))
        - pole_mass
    )
    if not pole_mass > 0:
        raise ValueError(f"pole mass must be > 0 kg, the model's is {pole_mass}")
    if not cart_mass > 0:
        raise ValueError(f"cart mass must be > 0 kg, the model's is {cart_mass}")

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # at qpos0
    axis = data.xaxis[hid].copy()
    anchor = data.xanchor[hid]
    slide_dir = data.xaxis[sid]
    gravity = np.asarray(model.opt.gravity, dtype=float)
    g = float(np.linalg.norm(gravity))
    if not g > 0:
        raise ValueError("gravity must be non-zero")
    if abs(gravity @ slide_dir) > 1e-6 * g:
        raise ValueError("the slider must be horizontal (perpendicular to gravity)")
    if abs(axis @ slide_dir) > 1e-6 or abs(axis @ gravity) > 1e-6 * g:
        raise ValueError("the hinge axis must be horizontal and perpendicular to the slider")
    com = (
        sum(
            model.body_mass[b] * data.xipos[b]
            for b in range(model.nbody)
            if _descends(model, b, pole_body)
        )
        / pole_mass
    )
    r = com - anchor
    r_perp = r - (r @ axis) * axis
    length = float(np.linalg.norm(r_perp))
    if not length > 1e-9:
        raise ValueError("the pole's centre of mass lies on the hinge axis: pole_com must be > 0")
    up = -gravity / g
    cos_up = float(r_perp @ up) / length
    if cos_up > 1 - 1e-6:
        offset = 0.0
    elif cos_up < -1 + 1e-6:
        offset = math.pi
    else:
        raise ValueError(
            "at qpos0 the pole's centre of mass must be straight above or below the hinge"
        )
    swing = float(np.cross(axis, r_perp) @ slide_dir) / length
    sign = float(np.sign(swing) * math.cos(offset))

    inertia = 0.0  # about the axis through the pole's centre of mass
    for b in range(model.nbody):
        if not _descends(model, b, pole_body) or model.body_mass[b] == 0:
            continue
        rot = data.ximat[b].reshape(3, 3)
        local = rot.T @ axis
        inertia += float(local @ (model.body_inertia[b] * local))
        d = data.xipos[b] - com
        d_perp = d - (d @ axis) * axis
        inertia += float(model.body_mass[b] * (d_perp @ d_perp))
    sdof, hdof = int(model.jnt_dofadr[sid]), int(model.jnt_dofadr[hid])
    params = CartPoleParams(
        cart_mass=cart_mass + float(model.dof_armature[sdof]),
        pole_mass=pole_mass,
        pole_inertia=inertia + float(model.dof_armature[hdof]),
        pole_com=length,
        gravity=g,
        hinge_damping=float(model.dof_damping[hdof]),
    )

    act = _actuator(model, actuator, sid, slider)
    gear = float(model.actuator_gear[act, 0])
    gain = float(model.actuator_gainprm[act, 0])
    newton_per_ctrl = gear * gain
    if newton_per_ctrl == 0:
        raise ValueError(f"actuator {model.actuator(act).name!r} has zero gear or gain")
    ctrl_range = None
    limits: list[float] = []
    if model.actuator_ctrllimited[act]:
        lo, hi = (float(v) for v in model.actuator_ctrlrange[act])
        ctrl_range = (lo, hi)
        forces = sorted((lo * newton_per_ctrl, hi * newton_per_ctrl))
        if not forces[0] < 0 < forces[1]:
            raise ValueError("the actuator's ctrlrange must allow both push and pull")
        limits.append(min(-forces[0], forces[1]))
    if model.actuator_forcelimited[act]:
        flo, fhi = (float(v) for v in model.actuator_forcerange[act])
        limits.append(min(-flo * abs(gear), fhi * abs(gear)))
    if model.jnt_limited[sid]:
        lo, hi = (float(v) for v in model.jnt_range[sid])
        center, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    else:
        center, half = 0.0, None
    return CartPoleGeometry(
        params=params,
        slider_damping=float(model.dof_damping[sdof]),
        slider_qpos=int(model.jnt_qposadr[sid]),
        slider_dof=sdof,
        hinge_qpos=int(model.jnt_qposadr[hid]),
        hinge_dof=hdof,
        angle_sign=sign,
        angle_offset=offset,
        actuator=act,
        newton_per_ctrl=newton_per_ctrl,
        ctrl_range=ctrl_range,
        force_limit=min(limits) if limits else None,
        track_center=center,
        track_limit=half,
        timestep=float(model.opt.timestep),
        nu=int(model.nu),
    )


def _actuator(model: mujoco.MjModel, name: str | None, sid: int, slider: str) -> int:
    joint = mujoco.mjtTrn.mjTRN_JOINT
    on_slider = [
        i for i in range(model.nu)
        if model.actuator_trntype[i] == joint and model.actuator_trnid[i, 0] == sid
    ]  # fmt: skip
    if name is None:
        if len(on_slider) != 1:
            raise ValueError(
                f"expected exactly one actuator on joint {slider!r}, found {len(on_slider)}; "
                "name one with actuator="
            )
        act = on_slider[0]
    else:
        act = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if act < 0:
            raise ValueError(f"no actuator named {name!r} in the model")
        if act not in on_slider:
            raise ValueError(f"actuator {name!r} does not drive joint {slider!r}")
    plain = (
        model.actuator_dyntype[act] == mujoco.mjtDyn.mjDYN_NONE
        and model.actuator_gaintype[act] == mujoco.mjtGain.mjGAIN_FIXED
        and model.actuator_biastype[act] == mujoco.mjtBias.mjBIAS_NONE
    )
    if not plain:
        raise ValueError(f"actuator {model.actuator(act).name!r} must be a plain force motor")
    return act


class Policy:
    """``policy(t, qpos, qvel) -> ctrl`` for one model; zero-order hold at ``control_period``.

    ``qpos``/``qvel`` may be one state or a batch ``(n, nq)``; ``ctrl`` then has shape
    ``(nu,)`` or ``(n, nu)``, in the actuator's units, inside its ctrlrange. Call
    :meth:`reset` before each episode.
    """

    def __init__(self, geometry: CartPoleGeometry, controller, control_period: float | None):
        self.geometry = geometry
        self.controller = controller
        self.control_period = control_period
        self.reset()

    def reset(self) -> None:
        self._state = None
        self._next_time = -math.inf
        self._held: np.ndarray | None = None
        self.mode: np.ndarray | None = None

    def force(self, t: float, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Cart force in N, ``(n,)``, without the hold."""
        x = self.geometry.to_state(qpos, qvel)
        if self._state is None or self._state.integral.shape[0] != x.shape[0]:
            self._state = self.controller.init(x.shape[0])
        theta = wrap_angle(x[:, 1])
        if getattr(self.controller, "needs_plant_state", False):
            out, self._state = self.controller.step(
                self._state, t, theta, x[:, 3], (0.0, 0.0, 0.0), plant_state=x
            )
            self.mode = out.mode
            return out.u
        out, self._state = self.controller.step(self._state, t, theta, x[:, 3], (0.0, 0.0, 0.0))
        force = out.u + self.geometry.slider_damping * x[:, 2]
        limit = self.geometry.force_limit
        return force if limit is None else np.clip(force, -limit, limit)

    def __call__(self, t: float, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        single = np.ndim(qpos) == 1
        if self._held is None or self.control_period is None or t >= self._next_time - 1e-9:
            geo = self.geometry
            force = np.nan_to_num(self.force(t, qpos, qvel), nan=0.0)
            ctrl = np.zeros((force.shape[0], geo.nu))
            value = force / geo.newton_per_ctrl
            if geo.ctrl_range is not None:
                value = np.clip(value, *geo.ctrl_range)
            ctrl[:, geo.actuator] = value
            self._held = ctrl
            if self.control_period is not None:
                start = max(self._next_time, t) if self._next_time > -math.inf else t
                self._next_time = start + self.control_period
        return self._held[0].copy() if single else self._held.copy()


def make_policy(
    model: mujoco.MjModel,
    controller: str = "swingup",
    *,
    slider: str = "slider",
    hinge: str = "hinge",
    actuator: str | None = None,
    control_period: float | None = None,
    gains: dict[str, float] | None = None,
    balance_law: str = "pid-smc",
    swingup_gains: SwingUpGains | None = None,
) -> Policy:
    """A policy for any MuJoCo cart-pole with a slide and a hinge joint.

    ``controller`` is ``"swingup"`` (with ``balance_law`` after capture) or a balance law
    (``pid-smc``, ``pid-smc-eq``, ``smc``, ``pid``). ``control_period`` (s) holds each
    command for that long and integrates the surface's integral with it; ``None``
    computes on every call and assumes one call per physics step. ``gains`` override the
    paper's (swing-up: ``k = 5``, see :data:`SWINGUP_BALANCE_GAINS`).
    """
    geometry = read_cartpole(model, slider=slider, hinge=hinge, actuator=actuator)
    if control_period is not None:
        if not control_period > 0:
            raise ValueError(f"control_period must be > 0 s, got {control_period}")
        ratio = control_period / geometry.timestep
        if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1) or round(ratio) < 1:
            raise ValueError(
                f"control_period ({control_period} s) must be an integer multiple of the "
                f"model's timestep ({geometry.timestep} s)"
            )
    period = control_period or geometry.timestep
    names = ("swingup", *CONTROLLERS)
    if controller not in names:
        raise ValueError(f"controller must be one of {', '.join(names)}, got {controller!r}")
    law = balance_law if controller == "swingup" else controller
    if law not in CONTROLLERS:
        raise ValueError(f"balance_law must be one of {', '.join(CONTROLLERS)}, got {law!r}")
    base = SWINGUP_BALANCE_GAINS if controller == "swingup" else PAPER_GAINS
    all_gains = {**base, **(gains or {})}
    nominal = CartPoleNominal(geometry.params)
    balance = build_controller(
        law, model=nominal, gains=all_gains, control_period=period, input_sign=-1.0
    )
    if controller != "swingup":
        return Policy(geometry, balance, control_period)
    limit = geometry.force_limit
    if limit is None:  # unlimited actuator: pump with at most 1.5 g of cart acceleration
        limit = (
            1.5 * geometry.params.gravity * (geometry.params.cart_mass + geometry.params.pole_mass)
        )
    swing = SwingUpController(
        params=geometry.params, balance=balance, force_limit=float(limit),
        track_limit=geometry.track_limit, slider_damping=geometry.slider_damping,
        gains=swingup_gains or SwingUpGains(),
    )  # fmt: skip
    return Policy(geometry, swing, control_period)


def run_policy(
    model: mujoco.MjModel, policy: Policy, *, duration: float, qpos0=None, qvel0=None
) -> dict[str, np.ndarray]:
    """Step ``model`` with ``policy`` for ``duration`` s (one call per physics step).

    Returns ``time``, ``state`` (the controllers' ``(nt, 4)`` convention), ``ctrl``,
    ``force`` (N) and ``mode`` (swing-up policies) per physics step.
    """
    data = mujoco.MjData(model)
    if qpos0 is not None:
        data.qpos[:] = qpos0
    if qvel0 is not None:
        data.qvel[:] = qvel0
    mujoco.mj_forward(model, data)
    policy.reset()
    steps = round(duration / model.opt.timestep)
    geo = policy.geometry
    out = {
        "time": np.empty(steps),
        "state": np.empty((steps, 4)),
        "ctrl": np.empty((steps, model.nu)),
        "force": np.empty(steps),
        "mode": np.zeros(steps, dtype=np.int8),
    }
    for k in range(steps):
        out["time"][k] = data.time
        out["state"][k] = geo.to_state(data.qpos, data.qvel)[0]
        data.ctrl[:] = policy(data.time, data.qpos, data.qvel)
        out["ctrl"][k] = data.ctrl
        if policy.mode is not None:
            out["mode"][k] = policy.mode[0]
        mujoco.mj_step(model, data)
        out["force"][k] = data.actuator_force[geo.actuator]
    return out
