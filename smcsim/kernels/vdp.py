"""The forced Van der Pol oscillator compiled: the nominal model's ``(f, g)`` and the true
plant's RK4 step (:mod:`smcsim.plants.vdp`).
"""

from __future__ import annotations

from smcsim.kernels._cache import jit
from smcsim.kernels.layout import VDP_DAMPING, VDP_GAIN, VDP_STIFFNESS


@jit(inline="always")
def vdp_affine(kind, y, y_dot, q, i):
    """Van der Pol ``(f, g)``; ``q[i]``: ``MODEL_COLUMNS[VDP]`` (``a, mu, g``)."""
    drift = -q[i, VDP_STIFFNESS] * y + q[i, VDP_DAMPING] * (1.0 - y * y) * y_dot
    return drift, q[i, VDP_GAIN]


@jit(inline="always")
def vdp_step(xs, b, u, dj, step, h, p):
    """Van der Pol, ``p``: ``PLANT_COLUMNS[VDP]`` (``a, mu, g``)."""
    a, mu = p[VDP_STIFFNESS, b], p[VDP_DAMPING, b]
    f = p[VDP_GAIN, b] * u + dj
    pos, vel = xs[0, b], xs[1, b]
    k1p, k1v = vel, -a * pos + mu * (1 - pos * pos) * vel + f
    p2, v2 = pos + 0.5 * h * k1p, vel + 0.5 * h * k1v
    k2p, k2v = v2, -a * p2 + mu * (1 - p2 * p2) * v2 + f
    p3, v3 = pos + 0.5 * h * k2p, vel + 0.5 * h * k2v
    k3p, k3v = v3, -a * p3 + mu * (1 - p3 * p3) * v3 + f
    p4, v4 = pos + h * k3p, vel + h * k3v
    k4p, k4v = v4, -a * p4 + mu * (1 - p4 * p4) * v4 + f
    xs[0, b] = pos + h * (k1p + 2 * k2p + 2 * k3p + k4p) / 6.0
    xs[1, b] = vel + h * (k1v + 2 * k2v + 2 * k3v + k4v) / 6.0
