"""Cart-pole: parameters, the analytic nominal model, and the MuJoCo model builder.

Angle ``theta`` is measured from upright, positive tipping the pole towards +x; the
force ``F`` (N) pushes the cart along +x. The correct equations (PAPER-NOTES section 2;
the paper's eq. 48 drops the ``(M + m)`` factors and flips gravity) are::

    D      = (M + m)(I + m l^2) - (m l cos theta)^2
    theta'' = [(M + m) m g l sin theta - (m l)^2 theta'^2 sin theta cos theta
               - m l cos theta F] / D
    x''     = [(I + m l^2)(F + m l theta'^2 sin theta) - m^2 l^2 g sin theta cos theta] / D
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from smcsim._validate import check_range
from smcsim.models import model_path
from smcsim.plants._rows import columns

__all__ = [
    "CartPoleNominal",
    "CartPoleParams",
    "build_model",
    "build_spec",
    "pole_torque_for_theta_accel",
]


@dataclass(frozen=True)
class CartPoleParams:
    """Physical parameters in SI units; defaults are the paper's Table 1.

    ``pole_com`` is the hinge to pole centre-of-mass distance ``l`` (m), ``pole_inertia``
    the pole's inertia about its centre of mass (kg m^2). ``hinge_damping`` (N m s/rad)
    is viscous friction at the hinge, 0 in the paper; the cart's viscous friction does not
    enter ``theta''`` directly and is compensated in the force (see :mod:`smcsim.policy`).
    Each may be a ``(n,)`` array.
    """

    cart_mass: float | np.ndarray = 1.0
    pole_mass: float | np.ndarray = 0.1
    pole_inertia: float | np.ndarray = 0.006
    pole_com: float | np.ndarray = 0.3
    gravity: float | np.ndarray = 9.8
    hinge_damping: float | np.ndarray = 0.0

    def __post_init__(self) -> None:
        for name in ("cart_mass", "pole_mass", "pole_com", "gravity"):
            object.__setattr__(
                self, name, check_range(getattr(self, name), name, low=0.0, low_open=True)
            )
        for name in ("pole_inertia", "hinge_damping"):
            object.__setattr__(self, name, check_range(getattr(self, name), name, low=0.0))

    @property
    def hinge_inertia(self) -> float | np.ndarray:
        """Pole inertia about the hinge ``J = I + m l^2`` (kg m^2)."""
        return self.pole_inertia + self.pole_mass * self.pole_com**2


@numba.njit(cache=True)
def affine_row(y, y_dot, q):
    """Compiled ``(f, g)`` of one run; ``q = (M, m, I, l, g, hinge damping)``."""
    cart, pole, inertia, com, gravity, damping = q[0], q[1], q[2], q[3], q[4], q[5]
    ml = pole * com
    s, c = np.sin(y), np.cos(y)
    mlc = ml * c
    total = cart + pole
    den = total * (inertia + pole * com**2) - mlc**2
    num = total * ml * gravity * s - mlc * ml * y_dot**2 * s
    if damping != 0.0:
        num = num - total * damping * y_dot
    return num / den, -mlc / den


@dataclass(frozen=True)
class CartPoleNominal:
    """The analytic cart-pole as a controller sees it: output ``theta``, ``theta'' = f + g F``."""

    params: CartPoleParams = CartPoleParams()
    relative_degree: int = 2

    def denominator(self, theta: np.ndarray) -> np.ndarray:
        p = self.params
        ml = p.pole_mass * p.pole_com
        return (p.cart_mass + p.pole_mass) * (p.pole_inertia + p.pole_mass * p.pole_com**2) - (
            ml * np.cos(theta)
        ) ** 2

    def affine(self, t: float, y: np.ndarray, y_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``f(theta, theta')`` in rad/s^2 and ``g(theta)`` in rad/s^2 per N.

        ``g`` vanishes at ``theta = +-pi/2``: the model-based laws are singular there.
        """
        p = self.params
        ml = p.pole_mass * p.pole_com
        s, c = np.sin(y), np.cos(y)
        mlc = ml * c
        total = p.cart_mass + p.pole_mass
        den = total * (p.pole_inertia + p.pole_mass * p.pole_com**2) - mlc**2
        num = total * ml * p.gravity * s - mlc * ml * y_dot**2 * s
        if np.any(p.hinge_damping):
            num = num - total * p.hinge_damping * y_dot
        return num / den, -mlc / den

    affine_row = staticmethod(affine_row)

    def row_params(self, n: int) -> np.ndarray:
        """``(n, 6)`` per-run parameters for :func:`affine_row`."""
        p = self.params
        return columns(
            n, p.cart_mass, p.pole_mass, p.pole_inertia, p.pole_com, p.gravity, p.hinge_damping
        )

    def accelerations(
        self, theta: np.ndarray, theta_dot: np.ndarray, force: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(x'', theta'')`` for cart force ``force`` (N)."""
        p = self.params
        m, com, g = p.pole_mass, p.pole_com, p.gravity
        s, c = np.sin(theta), np.cos(theta)
        den = self.denominator(theta)
        x_acc = (
            (p.pole_inertia + m * com**2) * (force + m * com * theta_dot**2 * s)
            - m * com * c * (m * g * com * s - p.hinge_damping * theta_dot)
        ) / den
        drift, gain = self.affine(0.0, theta, theta_dot)
        theta_acc = drift + gain * force
        return x_acc, theta_acc


def pole_torque_for_theta_accel(
    params: CartPoleParams, theta: np.ndarray, d: np.ndarray
) -> np.ndarray:
    """Hinge torque (N m) that adds exactly ``d`` to ``theta''``: ``tau = d D / (M + m)``.

    This realises the paper's disturbance channel (eq. 4, ``d`` in the ``theta''``
    equation) in MuJoCo. It also moves the cart (``Delta x'' = -m l cos theta tau / D``).
    """
    ml_cos = params.pole_mass * params.pole_com * np.cos(theta)
    return d * (params.hinge_inertia - ml_cos**2 / (params.cart_mass + params.pole_mass))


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
    integrators = {
        "Euler": mujoco.mjtIntegrator.mjINT_EULER,
        "RK4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }
    if integrator not in integrators:
        raise ValueError(f"integrator must be one of {', '.join(integrators)}, got {integrator!r}")
    spec = mujoco.MjSpec.from_file(str(path or model_path("cartpole.xml")))
    spec.option.timestep = physics_step
    spec.option.integrator = integrators[integrator]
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
