"""The nominal models by kind (:class:`smcsim.plants.base.CompiledNominal`): ``(f, g)`` of
``y^(r) = f + g u`` for one run or a batch. Rows are indexed, not sliced: a slice is a new
array whose reference count threads sharing ``q`` would contend for.
"""

from __future__ import annotations

import numpy as np

from smcsim.kernels._cache import jit
from smcsim.kernels.cartpole import cartpole_affine
from smcsim.kernels.layout import CARTPOLE, NO_MODEL, TANK, VDP
from smcsim.kernels.tank import tank_affine
from smcsim.kernels.vdp import vdp_affine


@jit(inline="always")
def affine(kind, y, y_dot, q, i):
    """``(f, g)`` of nominal model ``kind`` (``NO_MODEL``: ``(0, 1)``); another kind raises."""
    if kind == CARTPOLE:
        return cartpole_affine(kind, y, y_dot, q, i)
    if kind == TANK:
        return tank_affine(kind, y, y_dot, q, i)
    if kind == VDP:
        return vdp_affine(kind, y, y_dot, q, i)
    if kind != NO_MODEL:
        raise ValueError("affine: unknown nominal model kind")
    return 0.0, 1.0


@jit()
def affine_batch(kind, y, y_dot, q):
    """``(f, g)``, each ``(n,)``, for ``(n, k)`` parameter rows ``q``."""
    n = y.shape[0]
    f, g = np.empty(n), np.empty(n)
    for i in range(n):
        f[i], g[i] = affine(kind, y[i], y_dot[i], q, i)
    return f, g
