"""Risk measures: one cost per point from its costs on several plants.

A robust tuning run scores each point on ``M`` plants drawn from a mismatch distribution;
its risk measure turns the ``(points, M)`` costs into the one number the optimiser sees:

- ``mean``: the mean over the plants (the expected cost);
- ``cvar:Q`` (``0 < Q <= 1``): the mean of the ``ceil(Q M)`` largest costs, the
  conditional value at risk of the worst fraction ``Q`` (``cvar:1`` is the mean);
- ``worst``: the largest cost.

Each is monotone in every per-plant cost: raising one plant's cost never lowers the
point's. So a lower bound of every plant's cost (what its run has run up so far, 0 for a
plant not yet run, the divergence penalty for a run that diverged) gives a lower bound
of the point's risk, which is what makes the cost cap exact for all three
(:class:`smcsim.tuning.cap.CostCap`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smcsim.sim.sums import row_sums

__all__ = ["RISKS", "Risk"]

RISKS = ("mean", "cvar:Q", "worst")


@dataclass(frozen=True)
class Risk:
    """A risk measure: ``kind`` ``mean``, ``cvar`` (over the worst fraction ``q``) or
    ``worst``."""

    kind: str = "mean"
    q: float = 1.0

    @classmethod
    def parse(cls, text: str) -> Risk:
        """``mean``, ``cvar:Q`` or ``worst``; ``ValueError`` naming ``--risk`` otherwise."""
        name, sep, value = str(text).strip().partition(":")
        if name in ("mean", "worst") and not sep:
            return cls(name)
        if name == "cvar" and sep:
            try:
                q = float(value)
            except ValueError:
                q = math.nan
            if not 0.0 < q <= 1.0:
                raise ValueError(
                    f"--risk cvar:Q needs the worst fraction Q in (0, 1], got {value!r}"
                )
            return cls("cvar", q)
        raise ValueError(f"--risk must be mean, cvar:Q (0 < Q <= 1) or worst, got {text!r}")

    def __str__(self) -> str:
        return f"cvar:{self.q:g}" if self.kind == "cvar" else self.kind

    def tail(self, plants: int) -> int:
        """How many of ``plants`` costs the measure averages."""
        if self.kind == "mean":
            return plants
        if self.kind == "worst":
            return 1
        return max(1, math.ceil(self.q * plants - 1e-9))

    def __call__(self, costs: np.ndarray) -> np.ndarray:
        """The risk of each row of ``costs`` ``(points, plants)``."""
        costs = np.atleast_2d(np.asarray(costs, dtype=np.float64))
        plants = costs.shape[1]
        if self.kind == "mean":
            return row_sums(costs) / plants
        k = self.tail(plants)
        if k == 1:
            return costs.max(axis=1)
        worst = np.partition(costs, plants - k, axis=1)[:, plants - k :]
        return row_sums(np.sort(worst, axis=1)) / k
