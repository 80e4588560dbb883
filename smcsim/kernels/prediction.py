"""Delay compensation compiled: the predictions of
:class:`smcsim.control.prediction.DelayCompensated` over the commands in flight, through
the nominal output model or, for the cart-pole, its full state.
"""

from __future__ import annotations

import numpy as np

from smcsim.kernels._cache import jit
from smcsim.kernels.cartpole import cartpole_accelerations
from smcsim.kernels.models import affine


@jit()
def predict_output_batch(kind, y, y_dot, in_flight, periods, h, substeps, q, relative_degree):
    """``(y, y')``, each ``(n,)``, carried over each run's last ``periods[i]`` commands in
    flight (a row of ``in_flight``, oldest first, the newest last) through
    ``y^(r) = f + g u`` on parameter rows ``q``: RK4, ``substeps`` steps of ``h`` a period;
    at relative degree 1 ``y' = f + g u`` and ``y'`` is returned as given. The compiled form
    of :meth:`smcsim.control.prediction.DelayCompensated._predict_output`."""
    n, depth = in_flight.shape
    y_out, v_out = np.empty(n), np.empty(n)
    for i in range(n):
        yi, vi = y[i], y_dot[i]
        start = depth - periods[i]
        for j in range(periods[i]):
            u = in_flight[i, start + j]
            if relative_degree == 1:
                for _ in range(substeps):
                    f, g = affine(kind, yi, vi, q, i)
                    k1 = f + g * u
                    f, g = affine(kind, yi + 0.5 * h * k1, vi, q, i)
                    k2 = f + g * u
                    f, g = affine(kind, yi + 0.5 * h * k2, vi, q, i)
                    k3 = f + g * u
                    f, g = affine(kind, yi + h * k3, vi, q, i)
                    k4 = f + g * u
                    yi = yi + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
                continue
            for _ in range(substeps):
                f, g = affine(kind, yi, vi, q, i)
                k1q, k1v = vi, f + g * u
                y2, v2 = yi + 0.5 * h * k1q, vi + 0.5 * h * k1v
                f, g = affine(kind, y2, v2, q, i)
                k2q, k2v = v2, f + g * u
                y3, v3 = yi + 0.5 * h * k2q, vi + 0.5 * h * k2v
                f, g = affine(kind, y3, v3, q, i)
                k3q, k3v = v3, f + g * u
                y4, v4 = yi + h * k3q, vi + h * k3v
                f, g = affine(kind, y4, v4, q, i)
                k4q, k4v = v4, f + g * u
                yi = yi + h * (k1q + 2 * k2q + 2 * k3q + k4q) / 6.0
                vi = vi + h * (k1v + 2 * k2v + 2 * k3v + k4v) / 6.0
        y_out[i], v_out[i] = yi, vi
    return y_out, v_out


@jit()
def predict_cartpole_batch(x, in_flight, periods, h, substeps, q):
    """The cart-pole states ``(n, 4)`` (``x, theta, x', theta'``) carried over each run's
    last ``periods[i]`` commands in flight through its accelerations on rows ``q``: RK4,
    ``substeps`` steps of ``h`` a period. The compiled form of
    :meth:`smcsim.control.prediction.DelayCompensated._predict_state`."""
    n, depth = in_flight.shape
    out = np.empty((n, 4))
    for i in range(n):
        p0, p1, v0, v1 = x[i, 0], x[i, 1], x[i, 2], x[i, 3]
        start = depth - periods[i]
        for j in range(periods[i]):
            u = in_flight[i, start + j]
            for _ in range(substeps):
                a0, a1 = cartpole_accelerations(p1, v1, u, q, i)
                k1q0, k1q1, k1v0, k1v1 = v0, v1, a0, a1
                q1, w0, w1 = p1 + 0.5 * h * k1q1, v0 + 0.5 * h * k1v0, v1 + 0.5 * h * k1v1
                a0, a1 = cartpole_accelerations(q1, w1, u, q, i)
                k2q0, k2q1, k2v0, k2v1 = w0, w1, a0, a1
                q1, w0, w1 = p1 + 0.5 * h * k2q1, v0 + 0.5 * h * k2v0, v1 + 0.5 * h * k2v1
                a0, a1 = cartpole_accelerations(q1, w1, u, q, i)
                k3q0, k3q1, k3v0, k3v1 = w0, w1, a0, a1
                q1, w0, w1 = p1 + h * k3q1, v0 + h * k3v0, v1 + h * k3v1
                a0, a1 = cartpole_accelerations(q1, w1, u, q, i)
                k4q0, k4q1, k4v0, k4v1 = w0, w1, a0, a1
                p0 = p0 + h * (k1q0 + 2 * k2q0 + 2 * k3q0 + k4q0) / 6.0
                p1 = p1 + h * (k1q1 + 2 * k2q1 + 2 * k3q1 + k4q1) / 6.0
                v0 = v0 + h * (k1v0 + 2 * k2v0 + 2 * k3v0 + k4v0) / 6.0
                v1 = v1 + h * (k1v1 + 2 * k2v1 + 2 * k3v1 + k4v1) / 6.0
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = p0, p1, v0, v1
    return out
