"""Forced Van der Pol oscillator (Section VI.3, eqs. 61-63).

``x1' = x2``, ``x2' = -a x1 + mu (1 - x1^2) x2 + u + d``, ``y = x1``; the paper has
``a = 2``, ``mu = 3``. Dimensionless state, time in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smcsim import kernels
from smcsim._validate import check_range
from smcsim.plants.base import AnalyticPlant, CompiledNominal, named_columns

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
class VanDerPolNominal(CompiledNominal):
    """``f = -a y + mu (1 - y^2) y'`` and ``g`` (the input gain, 1 in the paper)
    (:func:`smcsim.kernels.vdp_affine`)."""

    params: VanDerPolParams = VanDerPolParams()
    relative_degree: int = 2
    kernel = kernels.VDP

    def row_params(self, n: int) -> np.ndarray:
        """``(n, 3)``: stiffness, damping, input gain."""
        p = self.params
        names = kernels.MODEL_COLUMNS[self.kernel]
        return named_columns(
            names, n, stiffness=p.stiffness, damping=p.damping, input_gain=p.input_gain
        )


@dataclass(frozen=True)
class VanDerPolPlant(AnalyticPlant):
    """The "true" oscillator, fixed-step RK4 over a batch (:func:`smcsim.kernels.vdp.vdp_step`).
    State ``(n, 2)``: ``x1, x2``."""

    params: VanDerPolParams = VanDerPolParams()

    kernel = kernels.VDP
    state_names = ("x1", "x2")
    output_index = 0
    velocity_index = 1

    def row_params(self, n: int, h: float) -> np.ndarray:
        return VanDerPolNominal(self.params).row_params(n)
