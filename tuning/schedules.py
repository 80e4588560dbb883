"""The MPSO coefficient schedules of eq. 16, as printed, and the PSO stability region.

``i`` (and ``t``) is the iteration index, 0-based. Eq. 16 names ``i`` "the current number
particle"; read as the particle index the inertia would differ across the swarm within
one iteration, which the text's description (global search early, local late) does not
support, so the iteration index is used (``docs/paper.md``, MPSO).
"""

from __future__ import annotations

import numpy as np

__all__ = ["c1_schedule", "c2_schedule", "inertia_schedule", "stability_bound"]


def _iterations(i: np.ndarray | int, name: str) -> np.ndarray:
    arr = np.asarray(i)
    if not np.issubdtype(arr.dtype, np.integer) or np.any(arr < 0):
        raise ValueError(f"{name} (the iteration index) must be a non-negative integer, got {i!r}")
    return arr.astype(np.float64)


def inertia_schedule(i: np.ndarray | int, k_max: int) -> np.ndarray:
    """``w = 2 - (1 + 1 / (2 k_max))^i`` (eq. 16): 1 at ``i = 0``, about 0.35 at ``i = 90``."""
    if not (isinstance(k_max, int | np.integer) and k_max >= 1):
        raise ValueError(f"k_max must be an integer >= 1, got {k_max!r}")
    iterations = _iterations(i, "i")
    if np.any(iterations > k_max):
        raise ValueError(
            f"i (the iteration index) must lie in [0, k_max] = [0, {k_max}], got {i!r}"
        )
    return 2.0 - (1.0 + 1.0 / (2.0 * k_max)) ** iterations


def c1_schedule(t: np.ndarray | int) -> np.ndarray:
    """Cognitive coefficient ``C1 = exp(-0.05 t)`` (eq. 16): 1 falling to 0.011 at 90."""
    return np.exp(-0.05 * _iterations(t, "t"))


def c2_schedule(t: np.ndarray | int) -> np.ndarray:
    """Social coefficient ``C2 = exp(0.05 t) / (1 + 0.05 exp(0.05 t))`` (eq. 16).

    Rises from 0.952 to 16.4 at ``t = 90`` (towards 20 as ``t`` grows); a 90-iteration run
    updates at ``t = 0 .. 88`` and so reaches 16.06.
    """
    g = np.exp(0.05 * _iterations(t, "t"))
    return g / (1.0 + 0.05 * g)


def stability_bound(w: np.ndarray | float) -> np.ndarray:
    """Largest ``c1 + c2`` for order-2 stable PSO at inertia ``w``: Poli's bound for the
    stochastic swarm (uniform random factors), ``24 (1 - w^2) / (7 - 5 w)``.

    Valid for ``|w| < 1``; about 4 at ``w = 0.35``, far below the printed ``C2 ~ 16``. The
    deterministic recurrence (eq. 14, no random factors) is stable below ``2 (1 + w)``.
    """
    try:
        w = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"w must be a number or an array of numbers, got {w!r}") from None
    if not np.all(np.abs(w) < 1):  # NaN too
        raise ValueError(f"w must lie in (-1, 1), got {w}")
    return 24.0 * (1.0 - w**2) / (7.0 - 5.0 * w)
