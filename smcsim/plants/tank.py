"""Conical tank level loop (Section VI.2), in the units of ``docs/paper.md`` (point 3).

Level ``h`` in cm, time in s, inflow ``F_in`` in L/h (1 L/h = 1/3.6 cm^3/s), discharge
coefficient ``k`` in (L/h)/sqrt(cm), so that the steady level is ``(F_in / k)^2`` cm (the
paper's "cm^2/s" would give a 4 cm tank). ``A(h) = pi R^2 h^2 / H^2`` vanishes at an
empty tank, so the level is kept above ``level_floor_cm``; an overflowing tank stays at
``H``. The leak is an extra outflow ``leak_k sqrt(h)`` from ``leak_time_s`` on.

    A(h) h' = (F_in + d - k sqrt(h) - leak_k sqrt(h)) / 3.6
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smcsim import kernels
from smcsim._validate import check_range
from smcsim.plants.base import AnalyticPlant, CompiledNominal, named_columns

__all__ = ["TankNominal", "TankParams", "TankPlant"]

LPH_TO_CM3_PER_S = kernels.LPH_TO_CM3_PER_S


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
class TankNominal(CompiledNominal):
    """What the controller believes: ``h' = f(h) + g(h) F_in`` (relative degree 1), with
    ``f(h) = -k sqrt(h) / (3.6 A(h))`` in cm/s and ``g(h) = 1 / (3.6 A(h))`` per L/h
    (:func:`smcsim.kernels.tank_affine`)."""

    params: TankParams = TankParams()
    relative_degree: int = 1
    kernel = kernels.TANK

    def row_params(self, n: int) -> np.ndarray:
        p = self.params
        return named_columns(
            kernels.MODEL_COLUMNS[self.kernel],
            n,
            radius_cm=p.radius_cm,
            height_cm=p.height_cm,
            discharge=p.discharge,
            level_floor_cm=p.level_floor_cm,
        )


@dataclass(frozen=True)
class TankPlant(AnalyticPlant):
    """The "true" tank, fixed-step RK4 over a batch (:func:`smcsim.kernels.tank.tank_step`);
    may differ from the nominal model.

    State ``(n, 1)``: level in cm. ``leak_k`` in (L/h)/sqrt(cm) from ``leak_time_s`` on.
    """

    params: TankParams = TankParams()
    leak_k: float | np.ndarray = 0.0
    leak_time_s: float | np.ndarray = 0.0

    kernel = kernels.TANK
    state_names = ("level_cm",)
    output_index = 0
    velocity_index = None

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range(self.leak_k, "leak_k", low=0.0)
        check_range(self.leak_time_s, "leak_time", low=0.0)

    def row_params(self, n: int, h: float) -> np.ndarray:
        p = self.params
        leak_k = np.asarray(self.leak_k, dtype=np.float64)
        leak_step = np.where(leak_k > 0, np.floor(np.asarray(self.leak_time_s) / h + 1e-9), 1e300)
        return named_columns(
            kernels.PLANT_COLUMNS[self.kernel],
            n,
            radius_cm=p.radius_cm,
            height_cm=p.height_cm,
            discharge=p.discharge,
            leak_k=leak_k,
            leak_step=leak_step,
            level_floor_cm=p.level_floor_cm,
        )
