"""The MJCF cart-pole: build the shipped model with a scenario's limits, and read any
compiled cart-pole's physical parameters and coordinates.

:func:`read_cartpole` is the one model reader: the MuJoCo plant of the engine and the
policy adapter for foreign models both use it. It reads every physical parameter from
the compiled model (no XML parsing): cart and pole masses, the pole's inertia about its
centre of mass about the hinge axis and its centre-of-mass distance, gravity, joint
damping and armature, the actuator's gear, gain and ranges, and the slider range, and
maps the model's coordinates to the controllers' convention (``theta`` from upright,
positive tipping the pole towards the slider's +axis): a hinge defined the other way
round flips the sign, a pole that hangs at ``qpos = 0`` shifts the angle by ``pi``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from smcsim._validate import check_range
from smcsim.models import model_path
from smcsim.plants import mjlog
from smcsim.plants.cartpole import CartPoleParams
from smcsim.plants.mujoco_fields import INTEGRATOR_NAMES

mjlog.install()  # MuJoCo's warnings through Python from here on (see smcsim.plants.mjlog)

__all__ = [
    "INTEGRATORS",
    "CartPoleGeometry",
    "build_model",
    "build_spec",
    "read_cartpole",
    "tip_length",
]


def tip_length(model: mujoco.MjModel, params: CartPoleParams) -> float:
    """Hinge to pole tip (m): the site ``tip`` if the model has one, else twice ``pole_com``."""
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")
    if tip >= 0:
        return float(np.linalg.norm(model.site_pos[tip]))
    return 2.0 * float(np.mean(params.pole_com))


INTEGRATORS = dict(
    zip(
        INTEGRATOR_NAMES,
        (
            mujoco.mjtIntegrator.mjINT_EULER,
            mujoco.mjtIntegrator.mjINT_RK4,
            mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        ),
        strict=True,
    )
)


def build_model(
    *,
    track_limit: float | None = None,
    force_limit: float | None = None,
    physics_step: float = 0.001,
    integrator: str = "Euler",
    path: str | None = None,
) -> mujoco.MjModel:
    """Compile the shipped MJCF with a hard slider range and an actuator force limit.

    See :func:`build_spec` for the arguments.
    """
    return build_spec(
        track_limit=track_limit,
        force_limit=force_limit,
        physics_step=physics_step,
        integrator=integrator,
        path=path,
    ).compile()


def build_spec(
    *,
    track_limit: float | None = None,
    force_limit: float | None = None,
    physics_step: float = 0.001,
    integrator: str = "Euler",
    path: str | None = None,
    params: CartPoleParams | None = None,
) -> mujoco.MjSpec:
    """The shipped MJCF as an :class:`mujoco.MjSpec` with the scenario's limits applied.

    ``track_limit`` (m) makes the slider joint limited to ``[-track_limit, track_limit]``;
    ``force_limit`` (N) clamps the motor to ``[-force_limit, force_limit]``; ``None`` leaves
    each unlimited, as in the paper. ``params`` (scalars) replaces the masses, the pole's
    inertia and centre of mass, gravity and hinge damping (a mismatched "true" plant).
    """
    if track_limit is not None:
        check_range(track_limit, "track_limit", low=0.0, low_open=True)
    if force_limit is not None:
        check_range(force_limit, "force_limit", low=0.0, low_open=True)
    check_range(physics_step, "physics_step", low=0.0, low_open=True, high=0.05)
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    spec = mujoco.MjSpec.from_file(str(path or model_path("cartpole.xml")))
    spec.option.timestep = physics_step
    spec.option.integrator = INTEGRATORS[integrator]
    slider = spec.joint("slider")
    if track_limit is not None:
        slider.range = [-track_limit, track_limit]
        slider.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        rail = spec.geom("rail")
        rail.fromto = [-track_limit - 0.2, 0, 0, track_limit + 0.2, 0, 0]
    if force_limit is not None:
        motor = spec.actuator("force")
        motor.ctrlrange = [-force_limit, force_limit]
        motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    if params is not None:
        values = [np.ndim(getattr(params, f)) for f in ("cart_mass", "pole_mass", "pole_com")]
        if any(values):
            raise ValueError("build_spec takes scalar params; use MujocoCartPole for batches")
        spec.body("cart").mass = float(params.cart_mass)
        pole = spec.body("pole")
        pole.mass = float(params.pole_mass)
        pole.inertia = [float(params.pole_inertia)] * 3
        pole.ipos = [0.0, 0.0, float(params.pole_com)]
        spec.option.gravity = [0.0, 0.0, -float(params.gravity)]
        spec.joint("hinge").damping = [float(params.hinge_damping), 0.0, 0.0]
    return spec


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
    nq: int = 0  # the model's position coordinates, velocities: what a policy is given
    nv: int = 0

    def to_state(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """``(n, 4)``: cart position from the track centre, theta, their rates."""
        qpos, qvel = np.atleast_2d(qpos), np.atleast_2d(qvel)
        return np.stack(
            [
                qpos[:, self.slider_qpos] - self.track_center,
                self.angle_sign * qpos[:, self.hinge_qpos] + self.angle_offset,
                qvel[:, self.slider_dof],
                self.angle_sign * qvel[:, self.hinge_dof],
            ],
            axis=1,
        )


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
    model: mujoco.MjModel,
    *,
    slider: str = "slider",
    hinge: str = "hinge",
    actuator: str | None = None,
) -> CartPoleGeometry:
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
        nq=int(model.nq),
        nv=int(model.nv),
    )


def _actuator(model: mujoco.MjModel, name: str | None, sid: int, slider: str) -> int:
    joint = mujoco.mjtTrn.mjTRN_JOINT
    on_slider = [
        i
        for i in range(model.nu)
        if model.actuator_trntype[i] == joint and model.actuator_trnid[i, 0] == sid
    ]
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
