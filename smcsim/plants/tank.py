"""Conical tank level loop (Section VI.2), in the units of PAPER-NOTES section 3.

Level ``h`` in cm, time in s, inflow ``F_in`` in L/h (1 L/h = 1/3.6 cm^3/s), discharge
coefficient ``k`` in (L/h)/sqrt(cm), so that the steady level is ``(F_in / k)^2`` cm (the
paper's "cm^2/s" would give a 4 cm tank). ``A(h) = pi R^2 h^2 / H^2`` vanishes at an
empty tank, so the level is kept above ``level_floor_cm``; an overflowing tank stays at
``H``. The leak is an extra outflow ``leak_k sqrt(h)`` from ``leak_time_s`` on.

    A(h) h' = (F_in + d - k sqrt(h) - leak_k sqrt(h)) / 3.6
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from smcsim._validate import check_range
from smcsim.plants._rows import advance_batch, columns, nominal_affine

__all__ = ["TankNominal", "TankParams", "TankPlant"]

LPH_TO_CM3_PER_S = 1.0 / 3.6


@dataclass(frozen=True)
class TankParams:
    """Tank geometry and discharge; defaults are the paper's Table 3."""

    radius_cm: float | np.ndarray = 17.5
    height_cm: float | np.ndarray = 70.0
    discharge: float | np.ndarray = 55.0
    inflow_max_lph: float = 400.0
    level_floor_cm: float = 0.5

    def __post_init__(self) -> None:
        for name in ("radius_cm", "height_cm", "discharge", "inflow_max_lph", "level_floor_cm"):
            object.__setattr__(
                self, name, check_range(getattr(self, name), name, low=0.0, low_open=True)
            )

    def area(self, level: np.ndarray) -> np.ndarray:
        """Free-surface area in cm^2 at level ``level`` (cm)."""
        return np.pi * self.radius_cm**2 * level**2 / self.height_cm**2

    def steady_level(self, inflow_lph: np.ndarray) -> np.ndarray:
        """Closed-form steady level ``(F_in / k)^2`` in cm (no leak)."""
        return (np.asarray(inflow_lph) / self.discharge) ** 2


@numba.njit(cache=True)
def affine_row(y, y_dot, q):
    """Nominal ``(f, g)`` of one run; ``q = (R, H, k, floor)``."""
    level = max(y, q[3])
    gain = LPH_TO_CM3_PER_S / (np.pi * q[0] ** 2 * level**2 / q[1] ** 2)
    return -q[2] * np.sqrt(max(y, 0.0)) * gain, gain


@dataclass(frozen=True)
class TankNominal:
    """What the controller believes: ``h' = f(h) + g(h) F_in`` (relative degree 1)."""

    params: TankParams = TankParams()
    relative_degree: int = 1

    def row_params(self, n: int) -> np.ndarray:
        p = self.params
        return columns(n, p.radius_cm, p.height_cm, p.discharge, p.level_floor_cm)

    def affine(self, t: float, y: np.ndarray, y_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``f(h) = -k sqrt(h) / (3.6 A(h))`` in cm/s, ``g(h) = 1 / (3.6 A(h))`` per L/h."""
        return nominal_affine(self, y, y_dot)

    affine_row = staticmethod(affine_row)


@numba.njit(cache=True)
def _rate(x, q, ko, c, floor):
    x = max(x, floor)
    return (q - ko * np.sqrt(x)) / (c * x * x)


@numba.njit(cache=True)
def advance_row(x, u, d, k0, h, p):
    """RK4 over ``d.shape[0]`` sub-steps for one run, in place.

    ``p = (R, H, k, leak_k, leak_step, floor)``; the leak opens at sub-step ``leak_step``.
    """
    radius, height, discharge, leak_k, leak_step, floor = p[0], p[1], p[2], p[3], p[4], p[5]
    c = np.pi * radius**2 / height**2
    level = x[0]
    for j in range(d.shape[0]):
        ko = (discharge + (leak_k if k0 + j >= leak_step else 0.0)) * LPH_TO_CM3_PER_S
        q = (u + d[j]) * LPH_TO_CM3_PER_S
        k1 = _rate(level, q, ko, c, floor)
        k2 = _rate(level + 0.5 * h * k1, q, ko, c, floor)
        k3 = _rate(level + 0.5 * h * k2, q, ko, c, floor)
        k4 = _rate(level + h * k3, q, ko, c, floor)
        level = level + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        level = min(max(level, floor), height)
    x[0] = level


@dataclass(frozen=True)
class TankPlant:
    """The "true" tank, fixed-step RK4 over a batch; may differ from the nominal model.

    State ``(n, 1)``: level in cm. ``leak_k`` in (L/h)/sqrt(cm) from ``leak_time_s`` on.
    """

    params: TankParams = TankParams()
    leak_k: float = 0.0
    leak_time_s: float = 0.0

    state_names = ("level_cm",)
    output_index = 0
    velocity_index = None
    advance_row = staticmethod(advance_row)

    def __post_init__(self) -> None:
        check_range(self.leak_k, "leak_k", low=0.0)
        check_range(self.leak_time_s, "leak_time", low=0.0)

    def row_params(self, n: int, h: float) -> np.ndarray:
        p = self.params
        leak_step = float(np.floor(self.leak_time_s / h + 1e-9)) if self.leak_k > 0 else 1e300
        return columns(
            n, p.radius_cm, p.height_cm, p.discharge, self.leak_k, leak_step, p.level_floor_cm
        )

    def advance(self, x: np.ndarray, u: np.ndarray, d: np.ndarray, k0: int, h: float) -> np.ndarray:
        """Integrate ``d.shape[1]`` sub-steps of ``h`` s from step index ``k0``; ``(n, 1)``."""
        return advance_batch(
            advance_row,
            np.ascontiguousarray(x, dtype=np.float64),
            np.ascontiguousarray(u, dtype=np.float64),
            np.ascontiguousarray(d, dtype=np.float64),
            int(k0),
            float(h),
            self.row_params(x.shape[0], h),
        )
