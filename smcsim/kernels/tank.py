"""The conical tank compiled: the nominal model's ``(f, g)`` and the true plant's RK4 step
(:mod:`smcsim.plants.tank`).
"""

from __future__ import annotations

import numpy as np

from smcsim.kernels._cache import jit
from smcsim.kernels.layout import (
    LPH_TO_CM3_PER_S,
    TM_DISCHARGE,
    TM_FLOOR,
    TM_HEIGHT,
    TM_RADIUS,
    TP_DISCHARGE,
    TP_FLOOR,
    TP_HEIGHT,
    TP_LEAK,
    TP_LEAK_STEP,
    TP_RADIUS,
)


@jit(inline="always")
def tank_affine(kind, y, y_dot, q, i):
    """Tank ``(f, g)`` of ``h' = f + g F_in``; ``q[i]``: ``MODEL_COLUMNS[TANK]``
    (``R, H, k``, level floor)."""
    level = max(y, q[i, TM_FLOOR])
    area = np.pi * q[i, TM_RADIUS] ** 2 * level**2 / q[i, TM_HEIGHT] ** 2
    gain = LPH_TO_CM3_PER_S / area
    return -q[i, TM_DISCHARGE] * np.sqrt(max(y, 0.0)) * gain, gain


@jit(inline="always")
def _tank_rate(x, q, ko, c, floor):
    x = max(x, floor)
    return (q - ko * np.sqrt(x)) / (c * x * x)


@jit(inline="always")
def tank_step(xs, b, u, dj, step, h, p):
    """Tank, ``p``: ``PLANT_COLUMNS[TANK]`` (``R, H, k``, leak coefficient, leak step,
    level floor): the leak opens at physics step ``leak_step``; the level stays in
    [floor, H]."""
    radius, height, floor = p[TP_RADIUS, b], p[TP_HEIGHT, b], p[TP_FLOOR, b]
    c = np.pi * radius**2 / height**2
    leak = p[TP_LEAK, b] if step >= p[TP_LEAK_STEP, b] else 0.0
    ko = (p[TP_DISCHARGE, b] + leak) * LPH_TO_CM3_PER_S
    q = (u + dj) * LPH_TO_CM3_PER_S
    level = xs[0, b]
    k1 = _tank_rate(level, q, ko, c, floor)
    k2 = _tank_rate(level + 0.5 * h * k1, q, ko, c, floor)
    k3 = _tank_rate(level + 0.5 * h * k2, q, ko, c, floor)
    k4 = _tank_rate(level + h * k3, q, ko, c, floor)
    level = level + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
    xs[0, b] = min(max(level, floor), height)
