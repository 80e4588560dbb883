"""Sliding surfaces, switching functions and reaching laws (Singh & Padhy, Sections II and IV).

Every piece is a small frozen class that works on batches: gains may be scalars or
``(n,)`` arrays and every method takes and returns ``(n,)`` arrays.

Sign convention (``docs/paper.md``, control law): the plant is ``y^(r) = f + g u + d`` with
relative degree ``r`` in {1, 2}, the error is ``e = y_r - y`` (eq. 5) and a reaching law
``R(s)`` is the *target* of ``s'``, negative for positive ``s``.

Beside the paper's laws (of the general form ``-k s - ksc |s|^alpha sw(s)``, given by
``coefficients()``) there are two of ours: the super-twisting law, whose integral part ``v``
is state the controller carries (``twist_gain`` ``k2``: ``v' = -k2 sgn s``; 0 for the
memoryless laws), and Gao's discrete-time reaching law, which targets ``s[k+1]`` rather
than ``s'`` and so is realised on the nominal model discretised over the control period
(``discrete``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from smcsim._validate import check_range

__all__ = [
    "ConstantRate",
    "DiscreteRate",
    "Exponential",
    "PowerRate",
    "PowerRateExponential",
    "ReachingLaw",
    "Saturation",
    "Sign",
    "SlidingSurface",
    "SuperTwisting",
    "make_reaching_law",
]


@dataclass(frozen=True)
class Sign:
    """The discontinuous switching function ``sign(s)`` (eq. 26)."""

    def __call__(self, s: np.ndarray) -> np.ndarray:
        return np.sign(s)


@dataclass(frozen=True)
class Saturation:
    """Boundary layer ``sat(s / phi)`` of width ``phi > 0`` (eqs. 27-28)."""

    phi: float | np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "phi", check_range(self.phi, "phi", low=0.0, low_open=True))

    def __call__(self, s: np.ndarray) -> np.ndarray:
        return np.clip(s / self.phi, -1.0, 1.0)


Switching = Sign | Saturation


class _ContinuousLaw:
    """What a law of the general form ``-k s - ksc |s|^alpha sw(s)`` says of itself: no
    integral state (``twist_gain`` 0, :class:`SuperTwisting` has one) and a target for
    ``s'`` (not ``discrete``, as :class:`DiscreteRate` is)."""

    twist_gain: ClassVar[float] = 0.0
    discrete: ClassVar[bool] = False


@dataclass(frozen=True)
class ConstantRate(_ContinuousLaw):
    """Constant-rate reaching law ``s' = -eps sw(s)`` (switching part of eq. 21, eq. 25)."""

    eps: float | np.ndarray
    switching: Switching = field(default_factory=Sign)

    def __post_init__(self) -> None:
        object.__setattr__(self, "eps", check_range(self.eps, "ksc", low=0.0))

    def __call__(self, s: np.ndarray) -> np.ndarray:
        return -self.eps * self.switching(s)

    def coefficients(self) -> tuple:
        """``(k, ksc, alpha)`` of the general form ``-k s - ksc |s|^alpha sw(s)``."""
        return 0.0, self.eps, 0.0


@dataclass(frozen=True)
class Exponential(_ContinuousLaw):
    """Exponential reaching law ``s' = -k s - eps sw(s)`` (eq. 21)."""

    k: float | np.ndarray
    eps: float | np.ndarray
    switching: Switching = field(default_factory=Sign)

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", check_range(self.k, "k", low=0.0))
        object.__setattr__(self, "eps", check_range(self.eps, "ksc", low=0.0))

    def __call__(self, s: np.ndarray) -> np.ndarray:
        return -self.k * s - self.eps * self.switching(s)

    def coefficients(self) -> tuple:
        """``(k, ksc, alpha)`` of the general form ``-k s - ksc |s|^alpha sw(s)``."""
        return self.k, self.eps, 0.0


@dataclass(frozen=True)
class PowerRate(_ContinuousLaw):
    """Power-rate reaching law ``s' = -ksc |s|^alpha sw(s)``.

    Reaching is in finite time only for ``0 < alpha < 1``; the paper's range
    ``0 <= alpha <= 2`` is accepted (``alpha >= 1`` reaches asymptotically).
    """

    ksc: float | np.ndarray
    alpha: float | np.ndarray
    switching: Switching = field(default_factory=Sign)

    def __post_init__(self) -> None:
        object.__setattr__(self, "ksc", check_range(self.ksc, "ksc", low=0.0))
        object.__setattr__(self, "alpha", check_range(self.alpha, "alpha", low=0.0, high=2.0))

    def __call__(self, s: np.ndarray) -> np.ndarray:
        return -self.ksc * np.abs(s) ** self.alpha * self.switching(s)

    def coefficients(self) -> tuple:
        """``(k, ksc, alpha)`` of the general form ``-k s - ksc |s|^alpha sw(s)``."""
        return 0.0, self.ksc, self.alpha


@dataclass(frozen=True)
class PowerRateExponential(_ContinuousLaw):
    """The paper's power-rate exponential law ``s' = -k s - ksc |s|^alpha sw(s)`` (eq. 22).

    With ``sw = sat(s/phi)`` this is the law behind eq. 29.
    """

    k: float | np.ndarray
    ksc: float | np.ndarray
    alpha: float | np.ndarray
    switching: Switching = field(default_factory=Sign)

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", check_range(self.k, "k", low=0.0))
        object.__setattr__(self, "ksc", check_range(self.ksc, "ksc", low=0.0))
        object.__setattr__(self, "alpha", check_range(self.alpha, "alpha", low=0.0, high=2.0))

    def __call__(self, s: np.ndarray) -> np.ndarray:
        return -self.k * s - self.ksc * np.abs(s) ** self.alpha * self.switching(s)

    def coefficients(self) -> tuple:
        """``(k, ksc, alpha)`` of the general form ``-k s - ksc |s|^alpha sw(s)``."""
        return self.k, self.ksc, self.alpha


@dataclass(frozen=True)
class SuperTwisting:
    """Super-twisting law (ours): ``s' = -k1 |s|^(1/2) sgn(s) + v`` with ``v' = -k2 sgn(s)``.

    A continuous second-order sliding law: ``v`` integrates the switching, so the command
    is continuous and, for a disturbance on ``s'`` whose rate is bounded by ``L`` (and
    ``k2 > L``, ``k1`` large enough), ``s`` and ``s'`` reach 0 in finite time. Calling the
    law gives its memoryless part; ``v`` is the controller's state, integrated at the
    control period (``twist_gain``). Switching is ``sgn`` by definition.
    """

    k1: float | np.ndarray
    k2: float | np.ndarray

    discrete: ClassVar[bool] = False
    switching: ClassVar[Sign] = Sign()

    def __post_init__(self) -> None:
        object.__setattr__(self, "k1", check_range(self.k1, "st_k1", low=0.0))
        object.__setattr__(self, "k2", check_range(self.k2, "st_k2", low=0.0))

    @property
    def twist_gain(self) -> float | np.ndarray:
        """``k2`` of ``v' = -k2 sgn(s)``."""
        return self.k2

    def __call__(self, s: np.ndarray) -> np.ndarray:
        return -self.k1 * np.abs(s) ** 0.5 * np.sign(s)

    def coefficients(self) -> tuple:
        """``(k, ksc, alpha)`` of the memoryless part's general form."""
        return 0.0, self.k1, 0.5


@dataclass(frozen=True)
class DiscreteRate:
    """Gao's discrete-time reaching law (ours): ``s[k+1] = (1 - q T) s[k] - eps T sgn(s[k])``.

    ``qt`` is the per-period decay ``q T`` in ``[0, 1)`` and ``eps`` the switching rate (units
    of ``s`` per s). Divided by ``T`` the target is ``(s[k+1] - s[k]) / T = -q s - eps sgn(s)``,
    which calling the law gives; the controller realises it on the nominal model
    discretised over the period (:meth:`SlidingSurface.rate_split`'s ``hold``). On the
    nominal model the state then enters the quasi-sliding band ``|s| <= eps T / (1 - q T)``
    and settles on the 2-cycle ``s = +-eps T / (2 - q T)`` (Gao, Wang & Homaifa 1995).
    """

    qt: float | np.ndarray
    eps: float | np.ndarray
    period: float

    twist_gain: ClassVar[float] = 0.0
    discrete: ClassVar[bool] = True
    switching: ClassVar[Sign] = Sign()

    def __post_init__(self) -> None:
        qt = check_range(self.qt, "gao_qt", low=0.0, high=1.0, high_open=True)
        object.__setattr__(self, "qt", qt)
        object.__setattr__(self, "eps", check_range(self.eps, "gao_eps", low=0.0))
        check_range(self.period, "control_period", low=0.0, low_open=True)

    def __call__(self, s: np.ndarray) -> np.ndarray:
        return -(self.qt / self.period) * s - self.eps * np.sign(s)

    def coefficients(self) -> tuple:
        """``(k, ksc, alpha)`` of the per-period target's general form."""
        return self.qt / self.period, self.eps, 0.0


ReachingLaw = (
    ConstantRate | Exponential | PowerRate | PowerRateExponential | SuperTwisting | DiscreteRate
)

# "default": each controller's own (controllers.build_controller)
REACHING_LAWS = (
    "default",
    "constant",
    "exponential",
    "power",
    "power-exponential",
    "super-twisting",
    "discrete",
)


def make_reaching_law(
    name: str,
    *,
    k: float | np.ndarray,
    ksc: float | np.ndarray,
    alpha: float | np.ndarray,
    switching: Switching,
) -> ReachingLaw:
    """One of the paper's reaching laws by name (``constant``, ``exponential``, ``power``,
    ``power-exponential``) from the paper's gain names."""
    if name == "constant":
        return ConstantRate(eps=ksc, switching=switching)
    if name == "exponential":
        return Exponential(k=k, eps=ksc, switching=switching)
    if name == "power":
        return PowerRate(ksc=ksc, alpha=alpha, switching=switching)
    if name == "power-exponential":
        return PowerRateExponential(k=k, ksc=ksc, alpha=alpha, switching=switching)
    paper = ("constant", "exponential", "power", "power-exponential")
    raise ValueError(f"reaching_law must be one of {', '.join(paper)}, got {name!r}")


@dataclass(frozen=True)
class SlidingSurface:
    """PID-type sliding surface (eq. 6) for a plant of relative degree 1 or 2.

    Relative degree 2: ``s = Kp e + Kd e' + Ki z`` with ``z = int e dt``; on ``s = 0`` the
    error obeys ``Kd z'' + Kp z' + Ki z = 0``, Hurwitz iff ``Kd, Kp > 0`` and ``Ki >= 0``
    (``Ki = 0`` gives the classic first-order surface ``lambda e + e'`` with
    ``lambda = Kp / Kd``). Relative degree 1 (the tank, ``docs/paper.md``):
    ``s = Kp e + Ki z``, Hurwitz iff ``Kp > 0`` and ``Ki >= 0``; ``Kd`` is unused.
    """

    kp: float | np.ndarray
    ki: float | np.ndarray
    kd: float | np.ndarray
    relative_degree: int = 2

    def __post_init__(self) -> None:
        if self.relative_degree not in (1, 2):
            raise ValueError(f"relative_degree must be 1 or 2, got {self.relative_degree!r}")
        kp = check_range(self.kp, "kp", low=0.0, low_open=True)
        ki = check_range(self.ki, "ki", low=0.0)
        if self.relative_degree == 2:
            kd = check_range(self.kd, "kd", low=0.0, low_open=True)
        else:
            kd = check_range(self.kd, "kd")
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "ki", ki)
        object.__setattr__(self, "kd", kd)

    def value(self, e: np.ndarray, e_dot: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The sliding variable ``s``, ``(n,)``."""
        if self.relative_degree == 2:
            return self.kp * e + self.kd * e_dot + self.ki * z
        return self.kp * e + self.ki * z

    def rate_split(
        self,
        e: np.ndarray,
        e_dot: np.ndarray,
        ref_top: np.ndarray,
        drift: np.ndarray,
        input_gain: np.ndarray,
        hold: float | np.ndarray = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``s' = a - b u`` on the nominal model with ``d = 0``: return ``(a, b)``.

        ``ref_top`` is the reference's r-th derivative (``y_r''`` for degree 2). For degree
        2, ``a = Ki e + Kp e' + Kd (y_r'' - f)`` and ``b = Kd g`` (eq. 19); for degree 1,
        ``a = Ki e + Kp (y_r' - f)`` and ``b = Kp g``.

        ``hold`` (degree 2) adds to ``Kd`` in ``a`` and ``b``: with ``hold = Kp T / 2`` the
        pair is that of the period's increment, ``s[k+1] - s[k] = T (a - b u)``, with ``u``
        held, ``f``, ``g`` and ``y_r''`` taken constant over the period and ``z`` integrated
        by the rectangle rule (:meth:`hold_gain`); at degree 1 that increment needs none.
        """
        if self.relative_degree == 2:
            kd = self.kd + hold
            return self.ki * e + self.kp * e_dot + kd * (ref_top - drift), kd * input_gain
        return self.ki * e + self.kp * (ref_top - drift), self.kp * input_gain

    def hold_gain(self, period: float) -> float | np.ndarray:
        """The ``hold`` of :meth:`rate_split` that makes it a period's increment (``Kp T / 2``
        at degree 2: ``e[k+1] = e + T e' + T^2 / 2 e''``; 0 at degree 1)."""
        return self.kp * period / 2.0 if self.relative_degree == 2 else 0.0

    def poles(self) -> np.ndarray:
        """Poles of the sliding dynamics of ``z = int e`` in 1/s, ``(..., 2)`` or ``(..., 1)``."""
        kp, ki, kd = np.broadcast_arrays(self.kp, self.ki, self.kd)
        if self.relative_degree == 1:
            return (-ki / kp)[..., None]
        disc = np.sqrt((kp**2 - 4 * kd * ki).astype(complex))
        return np.stack([(-kp + disc) / (2 * kd), (-kp - disc) / (2 * kd)], axis=-1)
