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

from smcsim.controllers import ControllerState, ControlOutput, PIDController, SlidingModeController
from smcsim.laws import ConstantRate, Exponential, PowerRate, PowerRateExponential, Saturation

__all__ = ["CompiledController", "compilable", "law_row", "law_table", "run_chunk", "supported"]

RUNAWAY = 1e6
# Functions that take a compiled function as an argument are not cached on disk: numba's
# cache key for such an argument changes in every process, so the cache never hits, grows
# by one entry per process and can be corrupted by concurrent or interrupted writes.
UNCACHED = {"error_model": "numpy", "cache": False}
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
    """Whether this whole closed loop (analytic plant and law) can run compiled."""
    has_rows = hasattr(plant, "advance_row") and hasattr(plant, "row_params")
    return has_rows and compilable(controller)


@numba.njit(**UNCACHED)
def law_row(affine_row, y, y_dot, e, e_dot, z, r_dot, r_ddot, law, nominal, relative_degree,
            input_sign):  # fmt: skip
    """``(u, u_eq, u_sw, s)`` of one run: the PID, or ``u = (a - R(s)) / b``."""
    kp, ki, kd = law[0], law[1], law[2]
    if law[8] > 0.5:
        u = input_sign * (kp * e + ki * z + kd * e_dot)
        return u, u, 0.0, np.nan
    f, g = affine_row(y, y_dot, nominal)
    if relative_degree == 2:
        s = kp * e + kd * e_dot + ki * z
        a = ki * e + kp * e_dot + kd * (r_ddot - f)
        b = kd * g
    else:
        s = kp * e + ki * z
        a = ki * e + kp * (r_dot - f)
        b = kp * g
    if law[7] > 0.5:
        sw = min(max(s / law[6], -1.0), 1.0)
    else:
        sw = np.sign(s)
    reach = -law[3] * s - law[4] * np.abs(s) ** law[5] * sw
    u_eq = a / b
    u_sw = -reach / b
    return u_eq + u_sw, u_eq, u_sw, s


@numba.njit(**UNCACHED)
def _law_batch(affine_row, y, y_dot, z, r, r_dot, r_ddot, laws, nominal, relative_degree,
               input_sign, period, out):  # fmt: skip
    for i in range(y.shape[0]):
        e = r - y[i]
        e_dot = r_dot - y_dot[i]
        u, u_eq, u_sw, s = law_row(
            affine_row,
            y[i],
            y_dot[i],
            e,
            e_dot,
            z[i],
            r_dot,
            r_ddot,
            laws[i],
            nominal[i],
            relative_degree,
            input_sign,
        )
        out[0, i], out[1, i], out[2, i], out[3, i] = u, u_eq, u_sw, s
        out[4, i] = z[i] + e * period


@numba.njit(cache=True)
def _no_affine(y, y_dot, q):
    return 0.0, 1.0


class CompiledController:
    """A library controller with its per-period law computed in one compiled call.

    Same ``init`` / ``step`` as the controller it wraps (whose attributes it forwards);
    the arithmetic is :func:`law_row`'s, held to the Python laws by the tests.
    """

    def __init__(self, controller, n: int) -> None:
        self.inner = controller
        self.laws, self.relative_degree = law_table(controller, n)
        if isinstance(controller, PIDController):
            self.nominal, self.affine_row = np.zeros((n, 1)), _no_affine
        else:
            self.nominal = controller.model.row_params(n)
            self.affine_row = controller.model.affine_row
        self.input_sign = float(getattr(controller, "input_sign", 1.0))
        self.period = float(controller.control_period)
        self._out = np.empty((5, n))

    def __getattr__(self, name: str):
        return getattr(self.inner, name)

    def init(self, n: int) -> ControllerState:
        return ControllerState(integral=np.zeros(n))

    def step(self, state, t, y, y_dot, ref):
        out = self._out
        _law_batch(
            self.affine_row,
            np.ascontiguousarray(y, dtype=np.float64),
            np.ascontiguousarray(y_dot, dtype=np.float64),
            state.integral,
            float(ref[0]),
            float(ref[1]),
            float(ref[2]),
            self.laws,
            self.nominal,
            self.relative_degree,
            self.input_sign,
            self.period,
            out,
        )
        u, u_eq, u_sw, s, z = out.copy()
        return ControlOutput(u, u_eq, u_sw, s), ControllerState(integral=z)


def compilable(controller) -> bool:
    """Whether a controller's law has a compiled form (any plant)."""
    if isinstance(controller, PIDController):
        return True
    if type(controller) is not SlidingModeController:
        return False
    law = controller.reaching_law
    return hasattr(controller.model, "affine_row") and isinstance(
        law, ConstantRate | Exponential | PowerRate | PowerRateExponential
    )


@numba.njit(**UNCACHED)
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
            u, u_eq, u_sw, s = law_row(
                affine_row,
                y,
                y_dot,
                e,
                e_dot,
                z[i],
                r_dot,
                r_ddot,
                laws[i],
                nominal[i],
                relative_degree,
                input_sign,
            )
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
