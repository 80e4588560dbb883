"""Forced Van der Pol oscillator (Section VI.3, eqs. 61-63).

``x1' = x2``, ``x2' = -a x1 + mu (1 - x1^2) x2 + u + d``, ``y = x1``; the paper has
``a = 2``, ``mu = 3``. Dimensionless state, time in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from smcsim._validate import check_range
from smcsim.plants._rows import advance_batch, columns, nominal_affine

__all__ = ["VanDerPolNominal", "VanDerPolParams", "VanDerPolPlant"]


@dataclass(frozen=True)
class VanDerPolParams:
    stiffness: float | np.ndarray = 2.0
    damping: float | np.ndarray = 3.0
    input_gain: float | np.ndarray = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", check_range(self.stiffness, "stiffness"))
        object.__setattr__(self, "damping", check_range(self.damping, "damping"))
        object.__setattr__(
            self, "input_gain", check_range(self.input_gain, "input_gain", low=0.0, low_open=True)
        )


@numba.njit(cache=True)
def affine_row(y, y_dot, q):
    """Nominal ``(f, g)`` of one run; ``q = (a, mu, g)``."""
    return -q[0] * y + q[1] * (1.0 - y * y) * y_dot, q[2]


@dataclass(frozen=True)
class VanDerPolNominal:
    params: VanDerPolParams = VanDerPolParams()
    relative_degree: int = 2

    def row_params(self, n: int) -> np.ndarray:
        """``(n, 3)``: stiffness, damping, input gain."""
        p = self.params
        return columns(n, p.stiffness, p.damping, p.input_gain)

    def affine(self, t: float, y: np.ndarray, y_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``f = -a y + mu (1 - y^2) y'`` and ``g`` (the input gain, 1 in the paper)."""
        return nominal_affine(self, y, y_dot)

    affine_row = staticmethod(affine_row)


@numba.njit(cache=True)
def advance_row(x, u, d, k0, h, p):
    """RK4 over ``d.shape[0]`` sub-steps for one run, in place; ``p = (a, mu, g)``."""
    a, mu, b = p[0], p[1], p[2]
    pos, vel = x[0], x[1]
    for j in range(d.shape[0]):
        f = b * u + d[j]
        k1p, k1v = vel, -a * pos + mu * (1 - pos * pos) * vel + f
        p2, v2 = pos + 0.5 * h * k1p, vel + 0.5 * h * k1v
        k2p, k2v = v2, -a * p2 + mu * (1 - p2 * p2) * v2 + f
        p3, v3 = pos + 0.5 * h * k2p, vel + 0.5 * h * k2v
        k3p, k3v = v3, -a * p3 + mu * (1 - p3 * p3) * v3 + f
        p4, v4 = pos + h * k3p, vel + h * k3v
        k4p, k4v = v4, -a * p4 + mu * (1 - p4 * p4) * v4 + f
        pos = pos + h * (k1p + 2 * k2p + 2 * k3p + k4p) / 6.0
        vel = vel + h * (k1v + 2 * k2v + 2 * k3v + k4v) / 6.0
    x[0], x[1] = pos, vel


@dataclass(frozen=True)
class VanDerPolPlant:
    """The "true" oscillator, fixed-step RK4 over a batch. State ``(n, 2)``: ``x1, x2``."""

    params: VanDerPolParams = VanDerPolParams()

    state_names = ("x1", "x2")
    output_index = 0
    velocity_index = 1
    advance_row = staticmethod(advance_row)

    def row_params(self, n: int, h: float) -> np.ndarray:
        return VanDerPolNominal(self.params).row_params(n)

    def advance(self, x: np.ndarray, u: np.ndarray, d: np.ndarray, k0: int, h: float) -> np.ndarray:
        n = x.shape[0]
        return advance_batch(
            advance_row,
            np.ascontiguousarray(x, dtype=np.float64),
            np.ascontiguousarray(u, dtype=np.float64),
            np.ascontiguousarray(d, dtype=np.float64),
            int(k0),
            float(h),
            self.row_params(n, h),
        )
