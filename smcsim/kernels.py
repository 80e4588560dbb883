"""Every function smcsim compiles with numba, in one file.

numba invalidates a disk-cached function only when the source file that defines it
changes: a cached function calling a compiled function of another file would keep the
old code after that file changed. With every compiled function here the cache is exact.
No compiled function takes another as an argument (numba cannot cache those; their key
changes in every process): plants and nominal models are chosen by an integer ``kind``.

Per-run parameter rows (``q`` of a nominal model, ``p`` of a plant) are documented at
each kernel; the Python classes in :mod:`smcsim.plants` build them. Signal rows of the
closed-loop buffer are named after :data:`smcsim.result.SIGNALS`, law-table columns after
:data:`LAW_COLUMNS`.
"""

from __future__ import annotations

import numba
import numpy as np

from smcsim.result import SIGNALS

__all__ = [
    "CARTPOLE",
    "LAW_COLUMNS",
    "NO_MODEL",
    "TANK",
    "VDP",
    "advance",
    "advance_batch",
    "affine",
    "affine_batch",
    "law_batch",
    "law_row",
    "run_chunk",
]

# kinds of nominal model (affine) and plant (advance)
NO_MODEL, CARTPOLE, TANK, VDP = 0, 1, 2, 3
RUNAWAY = 1e6  # a state or control beyond this magnitude counts as diverged
LPH_TO_CM3_PER_S = 1.0 / 3.6

# one row of the law table: the general reaching law -k s - ksc |s|^alpha sw(s), with
# sw = sat(s / phi) if use_sat else sign(s); is_pid selects the plain PID on (kp, ki, kd)
LAW_COLUMNS = (
    "kp", "ki", "kd", "k", "ksc", "alpha", "phi", "use_sat", "is_pid", "aw_lo", "aw_hi",
)  # fmt: skip
KP, KI, KD, K, KSC, ALPHA, PHI, USE_SAT, IS_PID, AW_LO, AW_HI = (
    LAW_COLUMNS.index(c) for c in LAW_COLUMNS
)

(OUTPUT, REFERENCE, ERROR, SLIDING, CONTROL, CONTROL_EQ, CONTROL_SW, APPLIED, DISTURBANCE,
 ERROR_RATE) = (SIGNALS.index(name) for name in (
    "output", "reference", "error", "sliding", "control", "control_eq", "control_sw", "applied",
    "disturbance", "error_rate"))  # fmt: skip
assert len(SIGNALS) == 10, "every signal of SIGNALS is recorded by run_chunk"

# ----------------------------------------------------------------------------- models


@numba.njit(cache=True)
def cartpole_affine(y, y_dot, q):
    """Cart-pole ``(f, g)`` of ``theta'' = f + g F``; ``q = (M, m, I, l, g, hinge damping)``."""
    cart, pole, inertia, com, gravity, damping = q[0], q[1], q[2], q[3], q[4], q[5]
    ml = pole * com
    s, c = np.sin(y), np.cos(y)
    mlc = ml * c
    total = cart + pole
    den = total * (inertia + pole * com**2) - mlc**2
    num = total * ml * gravity * s - mlc * ml * y_dot**2 * s
    if damping != 0.0:
        num = num - total * damping * y_dot
    return num / den, -mlc / den


@numba.njit(cache=True)
def tank_affine(y, y_dot, q):
    """Tank ``(f, g)`` of ``h' = f + g F_in``; ``q = (R, H, k, floor)``."""
    level = max(y, q[3])
    gain = LPH_TO_CM3_PER_S / (np.pi * q[0] ** 2 * level**2 / q[1] ** 2)
    return -q[2] * np.sqrt(max(y, 0.0)) * gain, gain


@numba.njit(cache=True)
def vdp_affine(y, y_dot, q):
    """Van der Pol ``(f, g)``; ``q = (a, mu, g)``."""
    return -q[0] * y + q[1] * (1.0 - y * y) * y_dot, q[2]


@numba.njit(cache=True)
def affine(kind, y, y_dot, q):
    """``(f, g)`` of nominal model ``kind`` for one run (``NO_MODEL``: ``(0, 1)``)."""
    if kind == CARTPOLE:
        return cartpole_affine(y, y_dot, q)
    if kind == TANK:
        return tank_affine(y, y_dot, q)
    if kind == VDP:
        return vdp_affine(y, y_dot, q)
    return 0.0, 1.0


@numba.njit(cache=True)
def affine_batch(kind, y, y_dot, q):
    """``(f, g)``, each ``(n,)``, for ``(n, k)`` parameter rows ``q``."""
    n = y.shape[0]
    f, g = np.empty(n), np.empty(n)
    for i in range(n):
        f[i], g[i] = affine(kind, y[i], y_dot[i], q[i])
    return f, g


# ----------------------------------------------------------------------------- plants


@numba.njit(cache=True)
def _tank_rate(x, q, ko, c, floor):
    x = max(x, floor)
    return (q - ko * np.sqrt(x)) / (c * x * x)


@numba.njit(cache=True)
def tank_advance(x, u, d, k0, h, p):
    """RK4 over ``d.shape[0]`` sub-steps, in place; ``p = (R, H, k, leak_k, leak_step,
    floor)``, the leak opening at sub-step ``leak_step``; the level stays in [floor, H]."""
    radius, height, discharge, leak_k, leak_step, floor = p[0], p[1], p[2], p[3], p[4], p[5]
    c = np.pi * radius**2 / height**2
    level = x[0]
    for j in range(d.shape[0]):
        ko = (discharge + (leak_k if k0 + j >= leak_step else 0.0)) * LPH_TO_CM3_PER_S
        q = (u + d[j]) * LPH_TO_CM3_PER_S
        k1 = _tank_rate(level, q, ko, c, floor)
        k2 = _tank_rate(level + 0.5 * h * k1, q, ko, c, floor)
        k3 = _tank_rate(level + 0.5 * h * k2, q, ko, c, floor)
        k4 = _tank_rate(level + h * k3, q, ko, c, floor)
        level = level + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        level = min(max(level, floor), height)
    x[0] = level


@numba.njit(cache=True)
def vdp_advance(x, u, d, k0, h, p):
    """RK4 over ``d.shape[0]`` sub-steps, in place; ``p = (a, mu, g)``."""
    a, mu, b = p[0], p[1], p[2]
    pos, vel = x[0], x[1]
    for j in range(d.shape[0]):
        f = b * u + d[j]
        k1p, k1v = vel, -a * pos + mu * (1 - pos * pos) * vel + f
        p2, v2 = pos + 0.5 * h * k1p, vel + 0.5 * h * k1v
        k2p, k2v = v2, -a * p2 + mu * (1 - p2 * p2) * v2 + f
        p3, v3 = pos + 0.5 * h * k2p, vel + 0.5 * h * k2v
        k3p, k3v = v3, -a * p3 + mu * (1 - p3 * p3) * v3 + f
        p4, v4 = pos + h * k3p, vel + h * k3v
        k4p, k4v = v4, -a * p4 + mu * (1 - p4 * p4) * v4 + f
        pos = pos + h * (k1p + 2 * k2p + 2 * k3p + k4p) / 6.0
        vel = vel + h * (k1v + 2 * k2v + 2 * k3v + k4v) / 6.0
    x[0], x[1] = pos, vel


@numba.njit(cache=True)
def advance(kind, x, u, d, k0, h, p):
    """Advance one run of plant ``kind`` in place over ``d.shape[0]`` sub-steps of ``h``."""
    if kind == TANK:
        tank_advance(x, u, d, k0, h, p)
    elif kind == VDP:
        vdp_advance(x, u, d, k0, h, p)


@numba.njit(cache=True)
def advance_batch(kind, x, u, d, k0, h, p):
    """A copy of ``x`` with each run advanced over its ``d.shape[1]`` sub-steps."""
    out = x.copy()
    for i in range(x.shape[0]):
        advance(kind, out[i], u[i], d[i], k0, h, p[i])
    return out


# ----------------------------------------------------------------------------- laws


@numba.njit(cache=True, error_model="numpy")
def law_row(model, y, y_dot, e, e_dot, z, r_dot, r_ddot, law, nominal, relative_degree,
            input_sign):  # fmt: skip
    """``(u, u_eq, u_sw, s, direction)`` of one run: the PID, or ``u = (a - R(s)) / b``;
    ``direction`` is the sign of ``du/dz`` (for the anti-windup, :func:`next_integral`).

    The arithmetic is that of :class:`smcsim.controllers.SlidingModeController` and
    :class:`smcsim.controllers.PIDController`, term for term.
    """
    kp, ki, kd = law[KP], law[KI], law[KD]
    if law[IS_PID] > 0.5:
        u = input_sign * (kp * e + ki * z + kd * e_dot)
        return u, u, 0.0, np.nan, input_sign
    f, g = affine(model, y, y_dot, nominal)
    if relative_degree == 2:
        s = kp * e + kd * e_dot + ki * z
        a = ki * e + kp * e_dot + kd * (r_ddot - f)
        b = kd * g
    else:
        s = kp * e + ki * z
        a = ki * e + kp * (r_dot - f)
        b = kp * g
    if law[USE_SAT] > 0.5:
        sw = min(max(s / law[PHI], -1.0), 1.0)
    else:
        sw = np.sign(s)
    reach = -law[K] * s - law[KSC] * np.abs(s) ** law[ALPHA] * sw
    u_eq = a / b
    u_sw = -reach / b
    return u_eq + u_sw, u_eq, u_sw, s, np.sign(b)


@numba.njit(cache=True)
def next_integral(z, e, period, u, direction, lo, hi):
    """``z + e T``, unless the command ``u`` is beyond a limit and the step would push it
    further out (conditional integration; ``lo, hi = -inf, inf`` turns it off)."""
    step = e * period
    if (u > hi and direction * step > 0.0) or (u < lo and direction * step < 0.0):
        return z
    return z + step


@numba.njit(cache=True, error_model="numpy")
def law_batch(model, y, y_dot, z, r, r_dot, r_ddot, laws, nominal, relative_degree,
              input_sign, period, out):  # fmt: skip
    """One control period of ``n`` runs: rows ``u, u_eq, u_sw, s, z_next`` of ``out``."""
    for i in range(y.shape[0]):
        e = r - y[i]
        e_dot = r_dot - y_dot[i]
        u, u_eq, u_sw, s, direction = law_row(
            model, y[i], y_dot[i], e, e_dot, z[i], r_dot, r_ddot, laws[i], nominal[i],
            relative_degree, input_sign,
        )  # fmt: skip
        out[0, i], out[1, i], out[2, i], out[3, i] = u, u_eq, u_sw, s
        out[4, i] = next_integral(z[i], e, period, u, direction, laws[i, AW_LO], laws[i, AW_HI])


# ----------------------------------------------------------------------------- closed loop


@numba.njit(cache=True, error_model="numpy")
def run_chunk(
    plant, model, x, z, k_start, k_stop, nsub, h, period, ref, dist,
    truth, nominal, laws, relative_degree, input_sign, oi, vi, lo, hi,
    state_out, signals, valid, alive,
):  # fmt: skip
    """Closed-loop periods ``[k_start, k_stop)`` of every live run, in place.

    ``x (n, nx)`` and ``z (n,)`` carry the plant state and the error integral between
    chunks; ``dist (n, (k_stop - k_start) nsub)`` the per-sub-step disturbance; a run whose
    control or state runs away is marked in ``valid``/``alive`` and left.
    """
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
            u, u_eq, u_sw, s, direction = law_row(
                model, y, y_dot, e, e_dot, z[i], r_dot, r_ddot, laws[i], nominal[i],
                relative_degree, input_sign,
            )  # fmt: skip
            z[i] = next_integral(z[i], e, period, u, direction, laws[i, AW_LO], laws[i, AW_HI])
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
            advance(plant, row, applied, dist[i, j0 : j0 + nsub], k * nsub, h, truth[i])
            finite = True
            for c in range(row.shape[0]):
                if not np.abs(row[c]) < RUNAWAY:
                    finite = False
            if not finite:
                valid[i] = k + 1
                alive[i] = False
                break
