"""Per-run parameter tables and batch loops over the plants' compiled per-run functions."""

import numba
import numpy as np


@numba.njit(cache=False)  # takes a compiled function: see smcsim.fused.UNCACHED
def affine_batch(affine_row, y, y_dot, q):
    """``(f, g)``, each ``(n,)``, from a nominal model's ``affine_row`` and ``(n, k)`` params."""
    n = y.shape[0]
    f, g = np.empty(n), np.empty(n)
    for i in range(n):
        f[i], g[i] = affine_row(y[i], y_dot[i], q[i])
    return f, g


@numba.njit(cache=False)  # takes a compiled function: see smcsim.fused.UNCACHED
def advance_batch(advance_row, x, u, d, k0, h, p):
    """A copy of ``x`` advanced by ``advance_row`` over each run's ``d.shape[1]`` sub-steps."""
    out = x.copy()
    for i in range(x.shape[0]):
        advance_row(out[i], u[i], d[i], k0, h, p[i])
    return out


def columns(n: int, *values) -> np.ndarray:
    """``(n, len(values))`` float table, each scalar or ``(n,)`` value broadcast to a column."""
    return np.stack(
        [np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)) for v in values], axis=1
    )


def nominal_affine(nominal, y, y_dot) -> tuple[np.ndarray, np.ndarray]:
    """``(f, g)`` of a nominal model from its compiled ``affine_row`` and ``row_params``."""
    y = np.asarray(y, dtype=np.float64)
    return affine_batch(
        nominal.affine_row, y, np.asarray(y_dot, dtype=np.float64), nominal.row_params(y.shape[0])
    )
