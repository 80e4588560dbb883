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


@dataclass(frozen=True)
class TankNominal:
    """What the controller believes: ``h' = f(h) + g(h) F_in`` (relative degree 1)."""

    params: TankParams = TankParams()
    relative_degree: int = 1

    def _safe_area(self, y: np.ndarray) -> np.ndarray:
        return self.params.area(np.maximum(y, self.params.level_floor_cm))

    def drift(self, t: float, y: np.ndarray, y_dot: np.ndarray) -> np.ndarray:
        """``f(h) = -k sqrt(h) / (3.6 A(h))`` in cm/s."""
        h = np.maximum(y, 0.0)
        return -self.params.discharge * np.sqrt(h) * LPH_TO_CM3_PER_S / self._safe_area(y)

    def input_gain(self, t: float, y: np.ndarray, y_dot: np.ndarray) -> np.ndarray:
        """``g(h) = 1 / (3.6 A(h))`` in (cm/s) per (L/h)."""
        return LPH_TO_CM3_PER_S / self._safe_area(y)


@numba.njit(cache=True)
def _rk4_tank(level, inflow, d, k0, h, radius, height, discharge, leak_k, leak_step, floor):
    n, nsub = d.shape
    out = level.copy()
    for i in range(n):
        c = np.pi * radius[i] ** 2 / height[i] ** 2
        x = out[i]
        for j in range(nsub):
            outk = discharge[i] + (leak_k if k0 + j >= leak_step else 0.0)
            q = (inflow[i] + d[i, j]) * LPH_TO_CM3_PER_S
            ko = outk * LPH_TO_CM3_PER_S
            x1 = max(x, floor)
            k1 = (q - ko * np.sqrt(x1)) / (c * x1 * x1)
            x2 = max(x + 0.5 * h * k1, floor)
            k2 = (q - ko * np.sqrt(x2)) / (c * x2 * x2)
            x3 = max(x + 0.5 * h * k2, floor)
            k3 = (q - ko * np.sqrt(x3)) / (c * x3 * x3)
            x4 = max(x + h * k3, floor)
            k4 = (q - ko * np.sqrt(x4)) / (c * x4 * x4)
            x = x + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
            x = min(max(x, floor), height[i])
        out[i] = x
    return out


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

    def __post_init__(self) -> None:
        check_range(self.leak_k, "leak_k", low=0.0)
        check_range(self.leak_time_s, "leak_time", low=0.0)

    def advance(self, x: np.ndarray, u: np.ndarray, d: np.ndarray, k0: int, h: float) -> np.ndarray:
        """Integrate ``d.shape[1]`` sub-steps of ``h`` s from step index ``k0``; ``(n, 1)``."""
        n = x.shape[0]
        p = self.params
        leak_step = int(np.floor(self.leak_time_s / h + 1e-9)) if self.leak_k > 0 else 2**62
        out = _rk4_tank(
            np.ascontiguousarray(x[:, 0]),
            np.ascontiguousarray(u, dtype=np.float64),
            np.ascontiguousarray(d),
            int(k0),
            float(h),
            np.broadcast_to(p.radius_cm, (n,)).astype(np.float64),
            np.broadcast_to(p.height_cm, (n,)).astype(np.float64),
            np.broadcast_to(p.discharge, (n,)).astype(np.float64),
            float(self.leak_k),
            leak_step,
            float(p.level_floor_cm),
        )
        return out[:, None]
