"""Closed-loop episodes of the analytic plants in one compiled call per chunk of periods.

For a Python-level loop the per-period overhead of a small batch dominates an analytic
plant (a few microseconds of physics per period). When the plant provides compiled
``advance_row`` / ``row_params`` and the controller is one of the library's laws (any
reaching law of :mod:`smcsim.laws`, or the PID), :func:`smcsim.engine.simulate` runs the
whole closed loop here instead. The arithmetic mirrors the Python laws term for term;
``tests/test_fused.py`` holds the two paths to the same trajectories.
"""

from __future__ import annotations

import numba
import numpy as np

from smcsim.controllers import PIDController, SlidingModeController
from smcsim.laws import ConstantRate, Exponential, PowerRate, PowerRateExponential, Saturation

__all__ = ["law_table", "supported"]

RUNAWAY = 1e6
# signal rows of the output buffer
(
    OUTPUT,
    REFERENCE,
    ERROR,
    SLIDING,
    CONTROL,
    CONTROL_EQ,
    CONTROL_SW,
    APPLIED,
    DISTURBANCE,
    ERROR_RATE,
) = range(10)


def law_table(controller, n: int) -> tuple[np.ndarray, int]:
    """Per-run law parameters ``(n, 9)``: kp, ki, kd, k, ksc, alpha, phi, use_sat, is_pid."""
    col = np.zeros((n, 9))
    if isinstance(controller, PIDController):
        col[:, 0], col[:, 1], col[:, 2] = controller.kp, controller.ki, controller.kd
        col[:, 8] = 1.0
        return col, 2
    surface, law = controller.surface, controller.reaching_law
    col[:, 0], col[:, 1], col[:, 2] = surface.kp, surface.ki, surface.kd
    if isinstance(law, ConstantRate):
        col[:, 4] = law.eps
    elif isinstance(law, Exponential):
        col[:, 3], col[:, 4] = law.k, law.eps
    elif isinstance(law, PowerRate):
        col[:, 4], col[:, 5] = law.ksc, law.alpha
    else:
        col[:, 3], col[:, 4], col[:, 5] = law.k, law.ksc, law.alpha
    if isinstance(law.switching, Saturation):
        col[:, 6], col[:, 7] = law.switching.phi, 1.0
    return col, surface.relative_degree


def supported(plant, controller) -> bool:
    """Whether this closed loop can run compiled."""
    if not (hasattr(plant, "advance_row") and hasattr(plant, "row_params")):
        return False
    if isinstance(controller, PIDController):
        return True
    if type(controller) is not SlidingModeController:
        return False
    law = controller.reaching_law
    return hasattr(controller.model, "affine_row") and isinstance(
        law, ConstantRate | Exponential | PowerRate | PowerRateExponential
    )


@numba.njit(cache=True, error_model="numpy")
def run_chunk(
    advance_row, affine_row, x, z, k_start, k_stop, nsub, h, period, ref, dist,
    truth, nominal, laws, relative_degree, input_sign, oi, vi, lo, hi,
    state_out, signals, valid, alive,
):  # fmt: skip
    n = x.shape[0]
    for i in range(n):
        if not alive[i]:
            continue
        row = x[i]
        for k in range(k_start, k_stop):
            y = row[oi]
            y_dot = row[vi] if vi >= 0 else 0.0
            r, r_dot, r_ddot = ref[k, 0], ref[k, 1], ref[k, 2]
            e = r - y
            e_dot = r_dot - y_dot
            kp, ki, kd = laws[i, 0], laws[i, 1], laws[i, 2]
            if laws[i, 8] > 0.5:
                u = input_sign * (kp * e + ki * z[i] + kd * e_dot)
                u_eq, u_sw, s = u, 0.0, np.nan
            else:
                f, g = affine_row(y, y_dot, nominal[i])
                if relative_degree == 2:
                    s = kp * e + kd * e_dot + ki * z[i]
                    a = ki * e + kp * e_dot + kd * (r_ddot - f)
                    b = kd * g
                else:
                    s = kp * e + ki * z[i]
                    a = ki * e + kp * (r_dot - f)
                    b = kp * g
                if laws[i, 7] > 0.5:
                    sw = min(max(s / laws[i, 6], -1.0), 1.0)
                else:
                    sw = np.sign(s)
                reach = -laws[i, 3] * s - laws[i, 4] * np.abs(s) ** laws[i, 5] * sw
                u_eq = a / b
                u_sw = -reach / b
                u = u_eq + u_sw
            z[i] = z[i] + e * period
            applied = min(max(u, lo), hi)
            j0 = (k - k_start) * nsub
            dmean = 0.0
            for j in range(nsub):
                dmean += dist[i, j0 + j]
            state_out[k, i, :] = row
            signals[OUTPUT, k, i] = y
            signals[REFERENCE, k, i] = r
            signals[ERROR, k, i] = e
            signals[SLIDING, k, i] = s
            signals[CONTROL, k, i] = u
            signals[CONTROL_EQ, k, i] = u_eq
            signals[CONTROL_SW, k, i] = u_sw
            signals[APPLIED, k, i] = applied
            signals[DISTURBANCE, k, i] = dmean / nsub
            signals[ERROR_RATE, k, i] = e_dot if vi >= 0 else np.nan
            if not np.abs(applied) < RUNAWAY:
                valid[i] = k + 1
                alive[i] = False
                break
            advance_row(row, applied, dist[i, j0 : j0 + nsub], k * nsub, h, truth[i])
            finite = True
            for c in range(row.shape[0]):
                if not np.abs(row[c]) < RUNAWAY:
                    finite = False
            if not finite:
                valid[i] = k + 1
                alive[i] = False
                break
