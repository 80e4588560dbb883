"""Batch loops over the compiled per-run functions of the analytic plants."""

import numba
import numpy as np


@numba.njit(cache=True)
def affine_batch(affine_row, y, y_dot, q):
    """``(f, g)``, each ``(n,)``, from a nominal model's ``affine_row`` and ``(n, k)`` params."""
    n = y.shape[0]
    f, g = np.empty(n), np.empty(n)
    for i in range(n):
        f[i], g[i] = affine_row(y[i], y_dot[i], q[i])
    return f, g


@numba.njit(cache=True)
def advance_batch(advance_row, x, u, d, k0, h, p):
    """A copy of ``x`` advanced by ``advance_row`` over each run's ``d.shape[1]`` sub-steps."""
    out = x.copy()
    for i in range(x.shape[0]):
        advance_row(out[i], u[i], d[i], k0, h, p[i])
    return out
