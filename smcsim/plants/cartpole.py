"""Cart-pole algebra, below the plants and the controllers: parameters, the analytic
nominal model and its upright linearisation, the pole-channel torque, angle wrapping
and the track margin. No MuJoCo here (the MJCF lives in :mod:`smcsim.plants.mjcf`).
``theta''`` is computed once, by :func:`smcsim.kernels.cartpole_affine`; the swing-up's
inverse (force for a cart acceleration) and this linearisation are checked against it
and against MuJoCo by ``tests/plants/test_models.py``.

Angle ``theta`` is measured from upright, positive tipping the pole towards +x; the
force ``F`` (N) pushes the cart along +x. The correct equations (``docs/paper.md``, eq. 48;
the paper's eq. 48 drops the ``(M + m)`` factors and has wrong signs) are::

    D      = (M + m)(I + m l^2) - (m l cos theta)^2
    theta'' = [(M + m) m g l sin theta - (m l)^2 theta'^2 sin theta cos theta
               - m l cos theta F] / D
    x''     = [(I + m l^2)(F + m l theta'^2 sin theta) - m^2 l^2 g sin theta cos theta] / D
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smcsim import kernels
from smcsim._validate import check_range
from smcsim.plants.base import CompiledNominal, named_columns

__all__ = [
    "CHANNELS",
    "TRACK_MARGIN_M",
    "CartPoleNominal",
    "CartPoleParams",
    "pole_torque_for_theta_accel",
    "upright_linearisation",
    "wrap_angle",
]

# where a disturbance d enters: theta'' (rad/s^2), a force on the cart or at the pole tip (N)
CHANNELS = ("pole", "cart", "tip")
# a cart within this distance of the end of its track has hit the slider limit (m)
TRACK_MARGIN_M = 1e-3


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Angle wrapped to ``(-pi, pi]``."""
    return np.pi - np.mod(np.pi - theta, 2 * np.pi)


@dataclass(frozen=True)
class CartPoleParams:
    """Physical parameters in SI units; defaults are the paper's Table 1.

    ``pole_com`` is the hinge to pole centre-of-mass distance ``l`` (m), ``pole_inertia``
    the pole's inertia about its centre of mass (kg m^2). ``hinge_damping`` (N m s/rad)
    is viscous friction at the hinge, 0 in the paper; the cart's viscous friction does not
    enter ``theta''`` directly and is compensated in the force (see :mod:`smcsim.adapters.policy`).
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


@dataclass(frozen=True)
class CartPoleNominal(CompiledNominal):
    """The analytic cart-pole as a controller sees it: output ``theta``, ``theta'' = f + g F``.

    ``affine`` gives ``f(theta, theta')`` in rad/s^2 and ``g(theta)`` in rad/s^2 per N
    (:func:`smcsim.kernels.cartpole_affine`); ``g`` vanishes at ``theta = +-pi/2``, where
    the model-based laws are singular.
    """

    params: CartPoleParams = CartPoleParams()
    relative_degree: int = 2
    kernel = kernels.CARTPOLE

    def denominator(self, theta: np.ndarray) -> np.ndarray:
        p = self.params
        ml = p.pole_mass * p.pole_com
        return (p.cart_mass + p.pole_mass) * (p.pole_inertia + p.pole_mass * p.pole_com**2) - (
            ml * np.cos(theta)
        ) ** 2

    def row_params(self, n: int) -> np.ndarray:
        """``(n, 6)`` per-run parameters of :func:`smcsim.kernels.cartpole_affine`."""
        p = self.params
        return named_columns(
            kernels.MODEL_COLUMNS[self.kernel],
            n,
            **{name: getattr(p, name) for name in kernels.MODEL_COLUMNS[self.kernel]},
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


def upright_linearisation(
    cart_mass: float, pole_mass: float, pole_com: float, hinge_inertia: float, gravity: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``z' = A z + B F`` about upright at rest, ``z = (x, theta, x', theta')``.

    The module's equations linearised (``sin theta = theta``, ``cos theta = 1``, rates
    squared dropped, no hinge damping), with ``J = I + m l^2`` the hinge inertia; a test
    checks them against finite differences of :meth:`CartPoleNominal.accelerations`.
    """
    ml = pole_mass * pole_com
    den = (cart_mass + pole_mass) * hinge_inertia - ml**2
    a = np.zeros((4, 4))
    a[0, 2] = a[1, 3] = 1.0
    a[2, 1] = -(ml**2) * gravity / den
    a[3, 1] = (cart_mass + pole_mass) * ml * gravity / den
    b = np.array([[0.0], [0.0], [hinge_inertia / den], [-ml / den]])
    return a, b


def channel_gains(
    channel: str, params: CartPoleParams, theta: np.ndarray, tip_length: float
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised forces ``(slider N, hinge N m)`` per unit of a disturbance ``d``.

    ``pole``: the hinge torque that adds exactly ``d`` to ``theta''`` in the nominal model
    (the paper's eq. 4 channel, ``d`` in rad/s^2); ``cart``: a force ``d`` (N) on the cart;
    ``tip``: a horizontal force ``d`` (N) at ``tip_length`` (m) from the hinge, i.e.
    ``(d, d L cos theta)``. ``theta`` is taken at the start of the control period.
    """
    theta = np.asarray(theta, dtype=np.float64)
    if channel == "pole":
        return np.zeros_like(theta), pole_torque_for_theta_accel(params, theta, 1.0)
    if channel == "cart":
        return np.ones_like(theta), np.zeros_like(theta)
    if channel == "tip":
        return np.ones_like(theta), tip_length * np.cos(theta)
    raise ValueError(f"dist_channel must be one of {', '.join(CHANNELS)}, got {channel!r}")
