"""The laws compiled, one run at a time: the sliding-mode laws, the PID and the
linearising LQR as one law table (:data:`smcsim.kernels.layout.LAW_COLUMNS`; the Python
references are :mod:`smcsim.control.controllers` and :mod:`smcsim.control.lqr`), the
error integral with its anti-windup and the super-twisting state.
"""

from __future__ import annotations

import numpy as np

from smcsim.kernels._cache import jit
from smcsim.kernels.layout import (
    ALPHA,
    AW_HI,
    AW_LO,
    HOLD,
    IS_FL,
    IS_PID,
    K2,
    KD,
    KI,
    KP,
    KSC,
    PHI,
    USE_SAT,
    K,
)
from smcsim.kernels.models import affine


@jit(error_model="numpy", inline="always")
def law_row(
    model_fn,
    model,
    y,
    y_dot,
    e,
    e_dot,
    z,
    w,
    r_dot,
    r_ddot,
    laws,
    nominal,
    i,
    relative_degree,
    input_sign,
):
    """``(u, u_eq, u_sw, s, direction)`` of run ``i`` (rows ``laws[i]``, ``nominal[i]``,
    ``(f, g)`` from ``model_fn(model, ...)``, error integral ``z``, super-twisting state
    ``w``): the PID, or ``u = (a - R(s) - w) / b``; ``direction`` is the sign of ``du/dz``
    (for the anti-windup, :func:`next_integral`; ``du/dw`` is ``-direction``).

    The arithmetic is that of :class:`smcsim.control.controllers.SlidingModeController`,
    :class:`smcsim.control.controllers.PIDController` and
    :class:`smcsim.control.lqr.LinearisingLQR`, term for term.
    """
    kp, ki, kd = laws[i, KP], laws[i, KI], laws[i, KD]
    if laws[i, IS_PID] > 0.5:
        u = input_sign * (kp * e + ki * z + kd * e_dot)
        return u, u, 0.0, np.nan, input_sign
    f, g = model_fn(model, y, y_dot, nominal, i)
    if laws[i, IS_FL] > 0.5:
        top = r_ddot if relative_degree == 2 else r_dot
        linear = ki * z + kp * e + (kd * e_dot if relative_degree == 2 else 0.0)
        u = (top - f + linear) / g
        return u, u, 0.0, np.nan, np.sign(g)
    if relative_degree == 2:
        s = kp * e + kd * e_dot + ki * z
        kd_rate = kd + laws[i, HOLD]
        a = ki * e + kp * e_dot + kd_rate * (r_ddot - f)
        b = kd_rate * g
    else:
        s = kp * e + ki * z
        a = ki * e + kp * (r_dot - f)
        b = kp * g
    if laws[i, USE_SAT] > 0.5:
        sw = min(max(s / laws[i, PHI], -1.0), 1.0)
    else:
        sw = np.sign(s)
    reach = -laws[i, K] * s - laws[i, KSC] * np.abs(s) ** laws[i, ALPHA] * sw + w
    u_eq = a / b
    u_sw = -reach / b
    return u_eq + u_sw, u_eq, u_sw, s, np.sign(b)


@jit(inline="always")
def next_integral(z, e, period, u, direction, lo, hi):
    """``z + e T``, unless the command ``u`` is beyond a limit and the step would push it
    further out (conditional integration; ``lo, hi = -inf, inf`` turns it off)."""
    step = e * period
    if (u > hi and direction * step > 0.0) or (u < lo and direction * step < 0.0):
        return z
    return z + step


@jit(inline="always")
def state_lqr(gains, i, k0, k_i, x, theta, x_dot, theta_dot, xi):
    """The cart-pole's full-state LQR (:class:`smcsim.control.lqr.CartPoleLQR`) of run
    ``i``: ``F = -K (x, theta, x', theta') - k_i xi``, ``K`` in ``gains[i, k0:k0 + 4]``
    (``theta``, ``theta'`` taken about the reference), ``xi`` the cart's integral."""
    return (
        -(
            gains[i, k0] * x
            + gains[i, k0 + 1] * theta
            + gains[i, k0 + 2] * x_dot
            + gains[i, k0 + 3] * theta_dot
        )
        - k_i * xi
    )


@jit(inline="always")
def next_cart_integral(xi, x, period, u, k_i, lo, hi):
    """The full-state LQR's cart integral after a period: :func:`next_integral` of the
    cart's position (``du/dxi = -k_i``), 0 without an integral (``k_i = 0``)."""
    if k_i == 0.0:
        return 0.0
    return next_integral(xi, x, period, u, -np.sign(k_i), lo, hi)


@jit(inline="always")
def next_twist(w, s, period, u, direction, laws, i):
    """The super-twisting state after a period, ``w - k2 T sign(s)``, held as
    :func:`next_integral` holds ``z`` (``du/dw = -direction``); unchanged where ``k2 = 0``."""
    k2 = laws[i, K2]
    if k2 == 0.0:
        return w
    return next_integral(w, -k2 * np.sign(s), period, u, -direction, laws[i, AW_LO], laws[i, AW_HI])


@jit(error_model="numpy")
def law_batch(
    model,
    y,
    y_dot,
    z,
    w,
    r,
    r_dot,
    r_ddot,
    laws,
    nominal,
    relative_degree,
    input_sign,
    period,
    out,
):
    """One control period of ``n`` runs: rows ``u, u_eq, u_sw, s, z_next, w_next`` of ``out``;
    ``r, r_dot, r_ddot`` are each run's reference, ``(n,)`` each."""
    for i in range(y.shape[0]):
        e = r[i] - y[i]
        e_dot = r_dot[i] - y_dot[i]
        u, u_eq, u_sw, s, direction = law_row(
            affine,
            model,
            y[i],
            y_dot[i],
            e,
            e_dot,
            z[i],
            w[i],
            r_dot[i],
            r_ddot[i],
            laws,
            nominal,
            i,
            relative_degree,
            input_sign,
        )
        out[0, i], out[1, i], out[2, i], out[3, i] = u, u_eq, u_sw, s
        out[4, i] = next_integral(z[i], e, period, u, direction, laws[i, AW_LO], laws[i, AW_HI])
        out[5, i] = next_twist(w[i], s, period, u, direction, laws, i)
