"""Cart-pole models unlike ours, built with MjSpec: the foreign models that
:func:`smcsim.make_policy` is checked on (by the tests and the swing-up benchmark).

Installed as ``smcsim.models.foreign``.
"""

import mujoco
import numpy as np


def foreign_cartpole(
    *,
    pole_length: float = 1.0,
    pole_mass: float = 0.1,
    cart_mass: float = 1.0,
    gear: float = 10.0,
    ctrl_limit: float = 1.0,
    track: float = 1.8,
    timestep: float = 0.01,
    integrator: str = "RK4",
    hinge_axis: tuple[float, float, float] = (0.0, 1.0, 0.0),
    hanging_at_zero: bool = False,
    damping: tuple[float, float] = (0.0, 0.0),
    names: tuple[str, str] = ("rail_joint", "pivot"),
) -> mujoco.MjModel:
    """A cart-pole whose masses come from geoms (no explicit inertial)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    spec.option.gravity = [0, 0, -9.81]
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    cart = spec.worldbody.add_body(name="trolley", pos=[0, 0, 1.0])
    slide = cart.add_joint(name=names[0], type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    slide.range = [-track, track]
    slide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    slide.damping = [damping[0], 0, 0]
    cart.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.15, 0.1, 0.05], mass=cart_mass)
    pole = cart.add_body(name="stick")
    pivot = pole.add_joint(name=names[1], type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(hinge_axis))
    pivot.damping = [damping[1], 0, 0]
    end = -pole_length if hanging_at_zero else pole_length
    pole.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, end],
        size=[0.02, 0, 0],
        mass=pole_mass,
    )
    motor = spec.add_actuator(name="drive", target=names[0], trntype=mujoco.mjtTrn.mjTRN_JOINT)
    motor.gear[0] = gear
    motor.ctrlrange = [-ctrl_limit, ctrl_limit]
    motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return spec.compile()


def hanging_state(model, geometry, rng, noise=True):
    """qpos, qvel with the pole hanging (theta = pi) plus a small random perturbation."""
    qpos, qvel = np.zeros(model.nq), np.zeros(model.nv)
    # theta = sign * q + offset = pi
    qpos[geometry.hinge_qpos] = (np.pi - geometry.angle_offset) / geometry.angle_sign
    if noise:
        qpos[geometry.hinge_qpos] += rng.normal(0, 0.05)
        qpos[geometry.slider_qpos] += rng.normal(0, 0.05)
        qvel[geometry.hinge_dof] += rng.normal(0, 0.1)
        qvel[geometry.slider_dof] += rng.normal(0, 0.05)
    return qpos, qvel


NAMES = {"slider": "rail_joint", "hinge": "pivot"}


def foreign_models(track: float | None = None) -> dict[str, mujoco.MjModel]:
    """The cart-poles that differ from ours, by a short name; ``track`` overrides each range."""
    long = {} if track is None else {"track": track}
    return {
        # 1 m pole, masses from geoms, geared motor (ctrl +-1, gear 10), +-1.8 m, 10 ms RK4
        "long-geared-rk4": foreign_cartpole(**{"track": 1.8, **long}),
        # hinge axis reversed: positive joint angle tips the pole towards -x
        "flipped-hinge": foreign_cartpole(
            hinge_axis=(0.0, -1.0, 0.0),
            pole_length=0.6,
            gear=1.0,
            ctrl_limit=10.0,
            timestep=0.002,
            integrator="Euler",
            **{"track": 1.5, **long},
        ),
        # pole hanging at qpos = 0, joint damping, implicit integrator
        "hanging-at-zero-damped": foreign_cartpole(
            hanging_at_zero=True,
            damping=(0.1, 0.002),
            timestep=0.002,
            integrator="implicitfast",
            **{"track": 1.8, **long},
        ),
    }


def perturbed_hanging(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Scenario batch of ``n`` hanging starts, each state component perturbed."""
    return {
        "theta0": np.pi + rng.normal(0, 0.05, n),
        "x0": rng.normal(0, 0.05, n),
        "theta_dot0": rng.normal(0, 0.1, n),
        "x_dot0": rng.normal(0, 0.05, n),
    }


def swingup_outcome(out: dict, track_limit: float) -> tuple[float | None, bool]:
    """Swing-up time and success of a :func:`smcsim.adapters.policy.run_policy` trace."""
    from smcsim.plants.cartpole import wrap_angle

    theta = np.abs(wrap_angle(out["state"][:, 1]))
    x = np.abs(out["state"][:, 0])
    last = out["time"] >= out["time"][-1] - 2.0
    above = np.flatnonzero(theta >= 0.1)
    up = (
        None
        if above.size and above[-1] + 1 >= theta.size
        else (float(out["time"][above[-1] + 1]) if above.size else 0.0)
    )
    ok = bool(theta[last].max() < 0.05 and x[last].max() < 0.1 and x.max() < track_limit - 1e-3)
    return up, ok
