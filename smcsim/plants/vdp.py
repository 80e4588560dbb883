"""Forced Van der Pol oscillator (Section VI.3, eqs. 61-63).

``x1' = x2``, ``x2' = -a x1 + mu (1 - x1^2) x2 + u + d``, ``y = x1``; the paper has
``a = 2``, ``mu = 3``. Dimensionless state, time in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from smcsim._validate import check_range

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


@dataclass(frozen=True)
class VanDerPolNominal:
    params: VanDerPolParams = VanDerPolParams()
    relative_degree: int = 2

    def drift(self, t: float, y: np.ndarray, y_dot: np.ndarray) -> np.ndarray:
        p = self.params
        return -p.stiffness * y + p.damping * (1.0 - y * y) * y_dot

    def input_gain(self, t: float, y: np.ndarray, y_dot: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.params.input_gain, dtype=np.float64), np.shape(y))


@numba.njit(cache=True)
def _rk4_vdp(x, u, d, h, a, mu, b):
    n, nsub = d.shape
    out = x.copy()
    for i in range(n):
        p, v = out[i, 0], out[i, 1]
        for j in range(nsub):
            f = b[i] * u[i] + d[i, j]
            k1p, k1v = v, -a[i] * p + mu[i] * (1 - p * p) * v + f
            p2, v2 = p + 0.5 * h * k1p, v + 0.5 * h * k1v
            k2p, k2v = v2, -a[i] * p2 + mu[i] * (1 - p2 * p2) * v2 + f
            p3, v3 = p + 0.5 * h * k2p, v + 0.5 * h * k2v
            k3p, k3v = v3, -a[i] * p3 + mu[i] * (1 - p3 * p3) * v3 + f
            p4, v4 = p + h * k3p, v + h * k3v
            k4p, k4v = v4, -a[i] * p4 + mu[i] * (1 - p4 * p4) * v4 + f
            p = p + h * (k1p + 2 * k2p + 2 * k3p + k4p) / 6.0
            v = v + h * (k1v + 2 * k2v + 2 * k3v + k4v) / 6.0
        out[i, 0], out[i, 1] = p, v
    return out


@dataclass(frozen=True)
class VanDerPolPlant:
    """The "true" oscillator, fixed-step RK4 over a batch. State ``(n, 2)``: ``x1, x2``."""

    params: VanDerPolParams = VanDerPolParams()

    state_names = ("x1", "x2")
    output_index = 0
    velocity_index = 1

    def advance(self, x: np.ndarray, u: np.ndarray, d: np.ndarray, k0: int, h: float) -> np.ndarray:
        n = x.shape[0]
        p = self.params
        return _rk4_vdp(
            np.ascontiguousarray(x, dtype=np.float64),
            np.ascontiguousarray(u, dtype=np.float64),
            np.ascontiguousarray(d),
            float(h),
            np.broadcast_to(p.stiffness, (n,)).astype(np.float64),
            np.broadcast_to(p.damping, (n,)).astype(np.float64),
            np.broadcast_to(p.input_gain, (n,)).astype(np.float64),
        )
