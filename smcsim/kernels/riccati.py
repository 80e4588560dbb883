"""The discrete algebraic Riccati equation compiled, for the LQR designs of
:mod:`smcsim.control.lqr` (the Python reference is ``scipy.linalg.solve_discrete_are``).

A tuning run of the LQR designs one gain per particle per iteration, thousands a run, on
systems of 2 to 5 states; scipy's solver spends about a millisecond on each, most of it
in its checks and its balancing, not in the arithmetic. :func:`dare` is the structure-
preserving doubling algorithm (Chu, Fan and Lin 2005), which converges quadratically
where the pair is stabilisable and detectable: a few dozen small products and solves,
then one Newton (Hewer) step, which takes the doubling's rounding off the solution.
"""

from __future__ import annotations

import numpy as np

from smcsim.kernels._cache import jit


@jit()
def dare(a, b, q, r, tol, max_iter):
    """``(X, converged)``: the stabilising solution of ``X = A' X A - A' X B (R + B' X B)^-1
    B' X A + Q`` by doubling, stopped when an iteration changes ``X`` by at most ``tol``
    relative to its largest entry (``converged`` false if ``max_iter`` iterations do not
    get there or an iterate is not finite; ``X`` is then the last iterate). A singular
    ``I + G H`` raises numpy's ``LinAlgError``."""
    n = a.shape[0]
    eye = np.eye(n)
    ak = a.copy()
    g = np.ascontiguousarray(b) @ np.linalg.solve(r, np.ascontiguousarray(b.T))
    g = 0.5 * (g + g.T)
    h = 0.5 * (q + q.T)
    for _ in range(max_iter):
        w = eye + g @ h
        wa = np.linalg.solve(w, ak)  # (I + G H)^-1 A
        wg = np.linalg.solve(w, g)  # (I + G H)^-1 G
        h_next = h + ak.T @ h @ wa
        g = g + ak @ wg @ ak.T
        ak = ak @ wa
        h_next = 0.5 * (h_next + h_next.T)
        g = 0.5 * (g + g.T)
        change = np.abs(h_next - h).max()
        h = h_next
        if not np.all(np.isfinite(h)):
            return h, False
        if change <= tol * max(np.abs(h).max(), 1e-300):
            return _newton(a, b, q, r, h), True
    return h, False


@jit()
def _newton(a, b, q, r, x):
    """One Newton step of the Riccati equation from ``x``: the Stein equation ``X = Ac' X Ac
    + Q + K' R K`` of the closed loop ``Ac = A - B K`` of ``x``'s gain, solved through its
    Kronecker form (``n^2`` unknowns, ``n <= 5`` here)."""
    n = a.shape[0]
    k = np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a)
    ac = a - b @ k
    rhs = q + k.T @ r @ k
    # vec(Ac' X Ac) = (Ac' kron Ac') vec(X), row-major vec
    m = np.eye(n * n)
    for i in range(n):
        for j in range(n):
            for p in range(n):
                for s in range(n):
                    m[i * n + j, p * n + s] -= ac[p, i] * ac[s, j]
    v = np.linalg.solve(m, np.ascontiguousarray(rhs).reshape(n * n))
    out = v.reshape(n, n)
    return 0.5 * (out + out.T)
