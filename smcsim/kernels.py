"""Every function smcsim compiles with numba, in one file.

numba invalidates a disk-cached function only when the source file that defines it
changes: a cached function calling a compiled function of another file would keep the
old code after that file changed. With every compiled function here the cache is exact.
No entry point takes a compiled function as an argument (numba cannot cache those; their
key changes in every process): plants and nominal models are chosen by an integer
``kind``, or, for the whole closed loop, by one compiled function per plant
(:data:`RUN_CHUNK`) made from one loop in which the kind is a constant, so a run
compiles only its own plant.

Per-run parameter rows (``q`` of a nominal model, ``p`` of a plant) have named columns
(:data:`MODEL_COLUMNS`, :data:`PLANT_COLUMNS`), which the Python classes in
:mod:`smcsim.plants` fill by name; signal rows of the closed-loop buffer are named after
:data:`smcsim.result.SIGNALS`, law-table columns after :data:`LAW_COLUMNS`, and the closed
loop's arguments are one named record (:class:`ChunkArgs`).
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np

from smcsim.result import SIGNALS

__all__ = [
    "CARTPOLE",
    "LAW_COLUMNS",
    "MODEL_COLUMNS",
    "NO_MODEL",
    "PLANT_COLUMNS",
    "RUN_CHUNK",
    "TANK",
    "VDP",
    "ChunkArgs",
    "advance_batch",
    "advance_batch_split",
    "affine",
    "affine_batch",
    "law_batch",
    "law_row",
    "replay_cartpole_forces",
]

# kinds of nominal model (affine) and plant (advance)
NO_MODEL, CARTPOLE, TANK, VDP = 0, 1, 2, 3
RUNAWAY = 1e6  # a state or control beyond this magnitude counts as diverged
LPH_TO_CM3_PER_S = 1.0 / 3.6

# the columns of each kind's parameter rows, named as the plant classes name the fields
# (SI units for the cart-pole, cm and L/h for the tank); a kernel reads them by index
MODEL_COLUMNS = {
    CARTPOLE: ("cart_mass", "pole_mass", "pole_inertia", "pole_com", "gravity", "hinge_damping"),
    TANK: ("radius_cm", "height_cm", "discharge", "level_floor_cm"),
    VDP: ("stiffness", "damping", "input_gain"),
}
PLANT_COLUMNS = {
    # the twin of the MJCF cart-pole: the model's columns, then the slider's damping, the
    # motor's gain, the disturbance channel (CHANNEL_CODES), the hinge-to-tip length, and
    # the channel's generalised forces per unit of d over the current period (slider N,
    # hinge N m; set from the state at each period's start, as MuJoCo's plant takes them)
    CARTPOLE: (
        *MODEL_COLUMNS[CARTPOLE],
        "slider_damping",
        "motor_gain",
        "channel",
        "tip_length",
        "slider_per_d",
        "hinge_per_d",
        "slider_friction",
        "hinge_friction",
        "force_limit",
    ),
    # leak_step: the physics step from which the leak is open
    TANK: ("radius_cm", "height_cm", "discharge", "leak_k", "leak_step", "level_floor_cm"),
    VDP: MODEL_COLUMNS[VDP],
}
CP_CART, CP_POLE, CP_INERTIA, CP_COM, CP_GRAVITY, CP_DAMPING = range(6)
CPP_SLIDER_DAMPING, CPP_GAIN, CPP_CHANNEL, CPP_TIP, CPP_SLIDER_D, CPP_HINGE_D = range(6, 12)
CPP_SLIDER_FRICTION, CPP_HINGE_FRICTION, CPP_FORCE_LIMIT = range(12, 15)
# the joints' friction as MuJoCo's default soft constraint makes it (solref 0.02 s, 1;
# solimp 0.9, 0.95): R / A0 = (1 - 0.9) / 0.9, the reference acceleration -b v with
# b = 2 / (0.95 * 0.02); sweeps of projected Gauss-Seidel over the two joints
FRICTION_SOFT = (1.0 - 0.9) / 0.9
FRICTION_B = 2.0 / (0.95 * 0.02)
FRICTION_SWEEPS = 30
# the disturbance channels of smcsim.plants.cartpole.CHANNELS, by code
CHANNEL_CODES = {"pole": 0.0, "cart": 1.0, "tip": 2.0}
TM_RADIUS, TM_HEIGHT, TM_DISCHARGE, TM_FLOOR = range(4)
TP_RADIUS, TP_HEIGHT, TP_DISCHARGE, TP_LEAK, TP_LEAK_STEP, TP_FLOOR = range(6)
VDP_STIFFNESS, VDP_DAMPING, VDP_GAIN = range(3)
assert MODEL_COLUMNS[CARTPOLE].index("hinge_damping") == CP_DAMPING
assert PLANT_COLUMNS[CARTPOLE][:6] == MODEL_COLUMNS[CARTPOLE]
assert PLANT_COLUMNS[CARTPOLE].index("hinge_per_d") == CPP_HINGE_D
assert PLANT_COLUMNS[CARTPOLE].index("force_limit") == CPP_FORCE_LIMIT
assert MODEL_COLUMNS[TANK].index("level_floor_cm") == TM_FLOOR
assert PLANT_COLUMNS[TANK].index("level_floor_cm") == TP_FLOOR
assert PLANT_COLUMNS[TANK].index("leak_step") == TP_LEAK_STEP
assert MODEL_COLUMNS[VDP].index("input_gain") == VDP_GAIN

# one row of the law table: the general reaching law -k s - ksc |s|^alpha sw(s) + v, with
# sw = sat(s / phi) if use_sat else sign(s) and the super-twisting state v' = -k2 sign(s)
# (k2 = 0: v stays 0); hold adds to kd in the rate split (the discrete law's Kp T / 2);
# is_pid selects the plain PID on (kp, ki, kd), is_fl the feedback-linearising law
# u = (y_r^(r) - f + ki z + kp e + kd e') / g (the LQR)
LAW_COLUMNS = (
    "kp",
    "ki",
    "kd",
    "k",
    "ksc",
    "alpha",
    "phi",
    "use_sat",
    "is_pid",
    "is_fl",
    "aw_lo",
    "aw_hi",
    "k2",
    "hold",
)
KP, KI, KD, K, KSC, ALPHA, PHI, USE_SAT, IS_PID, IS_FL, AW_LO, AW_HI, K2, HOLD = (
    LAW_COLUMNS.index(c) for c in LAW_COLUMNS
)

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
) = (
    SIGNALS.index(name)
    for name in (
        "output",
        "reference",
        "error",
        "sliding",
        "control",
        "control_eq",
        "control_sw",
        "applied",
        "disturbance",
        "error_rate",
    )
)
assert len(SIGNALS) == 10, "every signal of SIGNALS is recorded by _run_chunk"

# ----------------------------------------------------------------------------- models
# (f, g) of one run: row i of the parameter table q. Rows are indexed, not sliced: a slice
# is a new array whose reference count threads sharing q would contend for.


@numba.njit(cache=True, inline="always")
def cartpole_affine(kind, y, y_dot, q, i):
    """Cart-pole ``(f, g)`` of ``theta'' = f + g F``; ``q[i]``: ``MODEL_COLUMNS[CARTPOLE]``
    (``M, m, I, l, g``, hinge damping)."""
    cart, pole, inertia, com = q[i, CP_CART], q[i, CP_POLE], q[i, CP_INERTIA], q[i, CP_COM]
    gravity, damping = q[i, CP_GRAVITY], q[i, CP_DAMPING]
    ml = pole * com
    s, c = np.sin(y), np.cos(y)
    mlc = ml * c
    total = cart + pole
    den = total * (inertia + pole * com**2) - mlc**2
    num = total * ml * gravity * s - mlc * ml * y_dot**2 * s
    if damping != 0.0:
        num = num - total * damping * y_dot
    return num / den, -mlc / den


@numba.njit(cache=True, inline="always")
def tank_affine(kind, y, y_dot, q, i):
    """Tank ``(f, g)`` of ``h' = f + g F_in``; ``q[i]``: ``MODEL_COLUMNS[TANK]``
    (``R, H, k``, level floor)."""
    level = max(y, q[i, TM_FLOOR])
    area = np.pi * q[i, TM_RADIUS] ** 2 * level**2 / q[i, TM_HEIGHT] ** 2
    gain = LPH_TO_CM3_PER_S / area
    return -q[i, TM_DISCHARGE] * np.sqrt(max(y, 0.0)) * gain, gain


@numba.njit(cache=True, inline="always")
def vdp_affine(kind, y, y_dot, q, i):
    """Van der Pol ``(f, g)``; ``q[i]``: ``MODEL_COLUMNS[VDP]`` (``a, mu, g``)."""
    drift = -q[i, VDP_STIFFNESS] * y + q[i, VDP_DAMPING] * (1.0 - y * y) * y_dot
    return drift, q[i, VDP_GAIN]


@numba.njit(cache=True, inline="always")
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


@numba.njit(cache=True)
def affine_batch(kind, y, y_dot, q):
    """``(f, g)``, each ``(n,)``, for ``(n, k)`` parameter rows ``q``."""
    n = y.shape[0]
    f, g = np.empty(n), np.empty(n)
    for i in range(n):
        f[i], g[i] = affine(kind, y[i], y_dot[i], q, i)
    return f, g


@numba.njit(cache=True)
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


@numba.njit(cache=True, inline="always")
def cartpole_accelerations(theta, theta_dot, force, q, i):
    """``(x'', theta'')`` of the cart-pole of row ``q[i]`` for cart force ``force`` (N):
    :meth:`smcsim.plants.cartpole.CartPoleNominal.accelerations` for one run."""
    pole, inertia, com = q[i, CP_POLE], q[i, CP_INERTIA], q[i, CP_COM]
    gravity, damping = q[i, CP_GRAVITY], q[i, CP_DAMPING]
    s, c = np.sin(theta), np.cos(theta)
    ml = pole * com
    den = (q[i, CP_CART] + pole) * (inertia + pole * com**2) - (ml * c) ** 2
    x_acc = (
        (inertia + pole * com**2) * (force + pole * com * theta_dot**2 * s)
        - pole * com * c * (pole * gravity * com * s - damping * theta_dot)
    ) / den
    f, g = cartpole_affine(CARTPOLE, theta, theta_dot, q, i)
    return x_acc, f + g * force


@numba.njit(cache=True)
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


# ----------------------------------------------------------------------------- plants
# One RK4 sub-step of one run: state column b of xs (nx, b) and of its parameters p
# (k, b), command u and disturbance dj held over the step, physics step index `step`.


@numba.njit(cache=True, inline="always")
def _tank_rate(x, q, ko, c, floor):
    x = max(x, floor)
    return (q - ko * np.sqrt(x)) / (c * x * x)


@numba.njit(cache=True, inline="always")
def tank_step(xs, b, u, dj, step, h, p):
    """Tank, ``p``: ``PLANT_COLUMNS[TANK]`` (``R, H, k``, leak coefficient, leak step,
    level floor): the leak opens at physics step ``leak_step``; the level stays in
    [floor, H]."""
    radius, height, floor = p[TP_RADIUS, b], p[TP_HEIGHT, b], p[TP_FLOOR, b]
    c = np.pi * radius**2 / height**2
    leak = p[TP_LEAK, b] if step >= p[TP_LEAK_STEP, b] else 0.0
    ko = (p[TP_DISCHARGE, b] + leak) * LPH_TO_CM3_PER_S
    q = (u + dj) * LPH_TO_CM3_PER_S
    level = xs[0, b]
    k1 = _tank_rate(level, q, ko, c, floor)
    k2 = _tank_rate(level + 0.5 * h * k1, q, ko, c, floor)
    k3 = _tank_rate(level + 0.5 * h * k2, q, ko, c, floor)
    k4 = _tank_rate(level + h * k3, q, ko, c, floor)
    level = level + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
    xs[0, b] = min(max(level, floor), height)


@numba.njit(cache=True, inline="always")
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


@numba.njit(cache=True, inline="always")
def cartpole_channel(xs, b, p):
    """Set run ``b``'s channel forces per unit of ``d`` from its state now (the period's
    start): ``pole`` the hinge torque ``D(theta) / (M + m)`` that adds exactly ``d`` to
    ``theta''`` on the plant, ``cart`` a force on the cart, ``tip`` a horizontal force at
    the tip, ``(1, L cos theta)``."""
    code, c = p[CPP_CHANNEL, b], np.cos(xs[1, b])
    if code == 0.0:
        ml_cos = p[CP_POLE, b] * p[CP_COM, b] * c
        hinge = p[CP_INERTIA, b] + p[CP_POLE, b] * p[CP_COM, b] ** 2
        p[CPP_SLIDER_D, b] = 0.0
        p[CPP_HINGE_D, b] = hinge - ml_cos**2 / (p[CP_CART, b] + p[CP_POLE, b])
    elif code == 1.0:
        p[CPP_SLIDER_D, b] = 1.0
        p[CPP_HINGE_D, b] = 0.0
    else:
        p[CPP_SLIDER_D, b] = 1.0
        p[CPP_HINGE_D, b] = p[CPP_TIP, b] * c


@numba.njit(cache=True, inline="always")
def _friction(p, b, f_slider, f_hinge, x_dot, theta_dot, m12):
    """The joints' Coulomb friction forces ``(slider N, hinge N m)`` as MuJoCo's solver makes
    them: each joint's frictionloss a soft constraint with the default ``solref (0.02, 1)``
    and ``solimp (0.9, 0.95, ...)``: reference acceleration ``-b v``, ``b = 2 / (0.95 *
    0.02 s)``, regulariser ``R = (1 - 0.9) / 0.9`` times the joint's inverse inertia at
    ``qpos0`` (upright), forces in ``[-mu, mu]`` by projected Gauss-Seidel on the inverse
    inertia ``M(q)^-1`` (damping explicit here, as in MuJoCo's constraint solve)."""
    cart, pole, inertia, com = p[CP_CART, b], p[CP_POLE, b], p[CP_INERTIA, b], p[CP_COM, b]
    m11, m22 = cart + pole, inertia + pole * com * com
    det = m11 * m22 - m12 * m12
    i11, i22, i12 = m22 / det, m11 / det, -m12 / det  # M(q)^-1
    ml = pole * com
    det0 = m11 * m22 - ml * ml  # M at qpos0 (theta = 0): MuJoCo's invweight0
    r_x = FRICTION_SOFT * m22 / det0
    r_t = FRICTION_SOFT * m11 / det0
    # the constraint-free accelerations and the reference's: the residual to cancel
    e_x = i11 * f_slider + i12 * f_hinge + FRICTION_B * x_dot
    e_t = i12 * f_slider + i22 * f_hinge + FRICTION_B * theta_dot
    mu_x, mu_t = p[CPP_SLIDER_FRICTION, b], p[CPP_HINGE_FRICTION, b]
    lx, lt = 0.0, 0.0
    for _ in range(FRICTION_SWEEPS):
        if mu_x > 0.0:
            res = e_x + (i11 + r_x) * lx + i12 * lt
            lx = min(max(lx - res / (i11 + r_x), -mu_x), mu_x)
        if mu_t > 0.0:
            res = e_t + i12 * lx + (i22 + r_t) * lt
            lt = min(max(lt - res / (i22 + r_t), -mu_t), mu_t)
    return lx, lt


@numba.njit(cache=True, inline="always")
def cartpole_step(xs, b, u, dj, step, h, p):
    """The MJCF cart-pole as MuJoCo's Euler integrator steps it: generalised forces (the
    motor's ``gain u``, ``u`` within the true force limit, the disturbance through the
    channel, viscous damping, gravity and the velocity product), accelerations from
    ``(M(q) + h diag(damping)) qacc = f`` (the joint damping integrated implicitly, as
    mj_Euler does, with the joints' Coulomb friction forces of :func:`_friction` added),
    then ``qvel += h qacc``, ``qpos += h qvel``. ``p``: ``PLANT_COLUMNS[CARTPOLE]``; no
    joint limit (a run ends before the track's end)."""
    cart, pole, inertia, com = p[CP_CART, b], p[CP_POLE, b], p[CP_INERTIA, b], p[CP_COM, b]
    gravity, hinge_damping, slider_damping = (
        p[CP_GRAVITY, b],
        p[CP_DAMPING, b],
        p[CPP_SLIDER_DAMPING, b],
    )
    theta, x_dot, theta_dot = xs[1, b], xs[2, b], xs[3, b]
    s, c = np.sin(theta), np.cos(theta)
    ml = pole * com
    limit = p[CPP_FORCE_LIMIT, b]
    force = p[CPP_GAIN, b] * min(max(u, -limit), limit)
    f_slider = (
        force + dj * p[CPP_SLIDER_D, b] - slider_damping * x_dot + ml * s * theta_dot * theta_dot
    )
    f_hinge = dj * p[CPP_HINGE_D, b] - hinge_damping * theta_dot + ml * gravity * s
    a11 = cart + pole + h * slider_damping
    a22 = inertia + pole * com * com + h * hinge_damping
    a12 = ml * c
    det = a11 * a22 - a12 * a12
    mu_x, mu_t = p[CPP_SLIDER_FRICTION, b], p[CPP_HINGE_FRICTION, b]
    if mu_x > 0.0 or mu_t > 0.0:
        lx, lt = _friction(p, b, f_slider, f_hinge, x_dot, theta_dot, ml * c)
        f_slider, f_hinge = f_slider + lx, f_hinge + lt
    x_dot = x_dot + h * (a22 * f_slider - a12 * f_hinge) / det
    theta_dot = theta_dot + h * (a11 * f_hinge - a12 * f_slider) / det
    xs[0, b] = xs[0, b] + h * x_dot
    xs[1, b] = theta + h * theta_dot
    xs[2, b] = x_dot
    xs[3, b] = theta_dot


@numba.njit(cache=True, inline="always")
def advance(step_fn, xs, u, d, m, k0, h, p, size):
    """Advance the first ``size`` runs of a block in place with ``step_fn`` over ``m``
    sub-steps of ``h`` from physics step ``k0`` with the commands ``u`` held: state
    columns ``xs (nx, b)``, parameter columns ``p (k, b)`` and the disturbance
    ``d (m, b)``, a row per sub-step.

    The loop over runs is innermost, so the compiler vectorises it; each run's arithmetic
    is that of a run stepped alone."""
    for j in range(m):
        for b in range(size):
            step_fn(xs, b, u[b], d[j, b], k0 + j, h, p)


@numba.njit(cache=True, inline="always")
def advance_split(step_fn, xs, u, d, m, k0, h, p, size):
    """:func:`advance` with a command per sub-step, ``u (m, b)`` like ``d``: a delay of
    physics steps that splits the period between two commands."""
    for j in range(m):
        for b in range(size):
            step_fn(xs, b, u[j, b], d[j, b], k0 + j, h, p)


@numba.njit(cache=True)
def advance_batch_split(kind, x, u, d, k0, h, p):
    """:func:`advance_batch` over one period whose command changes within it: ``u (n, m)``,
    a command per sub-step (the cart-pole's channel forces taken at the period's start, as
    for a held command)."""
    xs = np.ascontiguousarray(x.T)
    ut = np.ascontiguousarray(u.T)
    dt = np.ascontiguousarray(d.T)
    pt = np.ascontiguousarray(p.T)
    if kind == CARTPOLE:
        for b in range(xs.shape[1]):
            cartpole_channel(xs, b, pt)
        advance_split(cartpole_step, xs, ut, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    elif kind == TANK:
        advance_split(tank_step, xs, ut, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    elif kind == VDP:
        advance_split(vdp_step, xs, ut, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    else:
        raise ValueError("advance_batch_split: unknown plant kind")
    return np.ascontiguousarray(xs.T)


@numba.njit(cache=True)
def advance_batch(kind, x, u, d, k0, h, p):
    """States ``x (n, nx)`` of plant ``kind`` advanced over ``d.shape[1]`` sub-steps
    (``d (n, m)``, parameter rows ``p (n, k)``): a new ``(n, nx)`` array."""
    xs = np.ascontiguousarray(x.T)
    dt = np.ascontiguousarray(d.T)
    pt = np.ascontiguousarray(p.T)
    if kind == CARTPOLE:  # the channel's forces from the state at the call's start
        for b in range(xs.shape[1]):
            cartpole_channel(xs, b, pt)
        advance(cartpole_step, xs, u, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    elif kind == TANK:
        advance(tank_step, xs, u, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    elif kind == VDP:
        advance(vdp_step, xs, u, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    else:
        raise ValueError("advance_batch: unknown plant kind")
    return np.ascontiguousarray(xs.T)


# ----------------------------------------------------------------------------- laws


@numba.njit(cache=True, error_model="numpy", inline="always")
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


@numba.njit(cache=True, inline="always")
def next_integral(z, e, period, u, direction, lo, hi):
    """``z + e T``, unless the command ``u`` is beyond a limit and the step would push it
    further out (conditional integration; ``lo, hi = -inf, inf`` turns it off)."""
    step = e * period
    if (u > hi and direction * step > 0.0) or (u < lo and direction * step < 0.0):
        return z
    return z + step


@numba.njit(cache=True, inline="always")
def next_twist(w, s, period, u, direction, laws, i):
    """The super-twisting state after a period, ``w - k2 T sign(s)``, held as
    :func:`next_integral` holds ``z`` (``du/dw = -direction``); unchanged where ``k2 = 0``."""
    k2 = laws[i, K2]
    if k2 == 0.0:
        return w
    return next_integral(w, -k2 * np.sign(s), period, u, -direction, laws[i, AW_LO], laws[i, AW_HI])


@numba.njit(cache=True, error_model="numpy")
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


# ----------------------------------------------------------------------------- closed loop


# the arguments of a compiled closed loop (RUN_CHUNK), by name: see run_chunk in
# _closed_loop for what each holds
ChunkArgs = namedtuple(
    "ChunkArgs",
    (
        "rows",
        "live",
        "xs",
        "z",
        "w",
        "command",
        "p",
        "k_start",
        "k_stop",
        "nsub",
        "h",
        "period",
        "ref",
        "dist",
        "nominal",
        "laws",
        "relative_degree",
        "input_sign",
        "oi",
        "vi",
        "lo",
        "hi",
        "state_out",
        "signals",
        "valid",
        "alive",
        # the cart-pole's: the swing-up controller (swinging) with its per-run table, its
        # state and mode trace (n, nt); the output wrapped to (-pi, pi]; the track (per run,
        # inf for none), the margin a run ends at, and which runs left it
        "swinging",
        "sw",
        "swing_state",
        "mode_out",
        "wrap",
        "track",
        "track_margin",
        "left",
        # whole control periods of delay per run, and each run's ring of the commands in
        # transit (n, max delay + 2; one column without a delay)
        "delay",
        "ring",
    ),
)


def _closed_loop(kind):
    """The closed loop of plant ``kind`` (``CARTPOLE``, ``TANK`` or ``VDP``), for numba to
    compile: a
    closure over the integer ``kind`` alone (numba keys a closure's disk cache on the
    values it closes over; a compiled function there would change the key in every
    process). ``kind`` is a constant of the loop, so numba drops the other plant's branch
    before typing it, and the loop is compiled as it stands (written as a function inlined
    into one small function per plant, the copy numba makes of it cost more than the rest
    of its compile). A kind without a compiled loop is refused here, not run as another.
    """
    if kind not in (CARTPOLE, TANK, VDP):
        raise ValueError(
            f"no compiled closed loop for plant kind {kind!r}; kinds: CARTPOLE, TANK, VDP"
        )

    def run_chunk(args):
        """Closed-loop periods ``[k_start, k_stop)`` of a block of runs, in place; ``args``
        is a :class:`ChunkArgs`. Returns the number of slots in use (a run that ended in
        the last period gives its slot up at the next chunk's start).

        The block holds its runs in slots: slot ``b < live`` is run ``rows[b]`` of the batch,
        with its state column ``xs[:, b]``, error integral ``z[b]``, super-twisting state
        ``w[b]``, held command
        ``command[b]`` and plant parameters ``p[:, b]``, all carried between chunks. The slots
        of runs that have ended (``alive`` false: they ran away here, or the caller stopped
        them) are closed up at the next period, so only live runs are stepped. Rows of
        ``laws``, ``nominal``, ``valid``, ``alive``, the run-major trace ``state_out (n, nt,
        nx)`` and ``signals (len(SIGNALS), n, nt)``, and columns of the disturbance per
        sub-step ``dist ((k_stop - k_start) nsub, n)`` (or one column for all runs) are the
        batch's. A run whose control or state runs away is marked in ``valid``/``alive``;
        nothing of a run is written past the period it ended in (the caller fills that
        with NaN). Each period computes the law run by run, then steps the live runs at
        once. With the GIL released, threads run disjoint blocks of one batch; no two write
        the same cache line. The law's nominal model is the plant's own (the caller checks
        that; a PID's rows never call it).
        """
        rows = args.rows
        live = args.live
        xs = args.xs
        z = args.z
        w = args.w
        command = args.command
        p = args.p
        k_start = args.k_start
        k_stop = args.k_stop
        nsub = args.nsub
        h = args.h
        period = args.period
        ref = args.ref
        dist = args.dist
        nominal = args.nominal
        laws = args.laws
        relative_degree = args.relative_degree
        input_sign = args.input_sign
        oi = args.oi
        vi = args.vi
        lo = args.lo
        hi = args.hi
        state_out = args.state_out
        signals = args.signals
        valid = args.valid
        alive = args.alive
        swinging = args.swinging
        sw = args.sw
        swing_state = args.swing_state
        mode_out = args.mode_out
        wrap = args.wrap
        track = args.track
        track_margin = args.track_margin
        left = args.left
        delay = args.delay
        ring = args.ring
        nx = xs.shape[0]
        shared = dist.shape[1] == 1
        block_dist = np.empty((nsub, xs.shape[1]))  # this period's disturbance of the block
        ended = True  # the caller may have stopped runs since the last chunk
        for k in range(k_start, k_stop):
            if ended:
                live = _compact(live, rows, xs, z, w, command, p, alive)
                ended = False
                if live == 0:
                    return 0
            r, r_dot, r_ddot = ref[k, 0], ref[k, 1], ref[k, 2]
            j0 = (k - k_start) * nsub
            for j in range(nsub):
                for b in range(live):
                    block_dist[j, b] = dist[j0 + j, 0] if shared else dist[j0 + j, rows[b]]
            ended = False
            for b in range(live):
                i = rows[b]
                y = xs[oi, b]
                if wrap:
                    y = np.pi - np.mod(np.pi - y, 2.0 * np.pi)
                y_dot = xs[vi, b] if vi >= 0 else 0.0
                e = r - y
                e_dot = r_dot - y_dot
                # one call per plant, not affine(kind, ...): numba then types only this
                # plant's model (the dispatch costs 0.1 s of every cold compile)
                if kind == TANK:
                    u, u_eq, u_sw, s, direction = law_row(
                        tank_affine,
                        kind,
                        y,
                        y_dot,
                        e,
                        e_dot,
                        z[b],
                        w[b],
                        r_dot,
                        r_ddot,
                        laws,
                        nominal,
                        i,
                        relative_degree,
                        input_sign,
                    )
                elif kind == CARTPOLE and swinging:
                    u, u_eq, u_sw, s, mode = swingup_row(
                        i,
                        y,
                        y_dot,
                        xs[0, b],
                        xs[2, b],
                        sw,
                        swing_state,
                        laws,
                        nominal,
                        input_sign,
                        period,
                    )
                    mode_out[i, k] = np.int8(mode)
                    direction = 0.0
                elif kind == CARTPOLE:
                    u, u_eq, u_sw, s, direction = law_row(
                        cartpole_affine,
                        kind,
                        y,
                        y_dot,
                        e,
                        e_dot,
                        z[b],
                        w[b],
                        r_dot,
                        r_ddot,
                        laws,
                        nominal,
                        i,
                        relative_degree,
                        input_sign,
                    )
                else:
                    u, u_eq, u_sw, s, direction = law_row(
                        vdp_affine,
                        kind,
                        y,
                        y_dot,
                        e,
                        e_dot,
                        z[b],
                        w[b],
                        r_dot,
                        r_ddot,
                        laws,
                        nominal,
                        i,
                        relative_degree,
                        input_sign,
                    )
                if not swinging:  # the swing-up keeps its own state
                    z[b] = next_integral(
                        z[b], e, period, u, direction, laws[i, AW_LO], laws[i, AW_HI]
                    )
                    w[b] = next_twist(w[b], s, period, u, direction, laws, i)
                applied = min(max(u, lo), hi)
                # the command the plant gets: the one of delay[i] periods before (0 until
                # the first arrives), through the run's ring of commands in transit
                size = ring.shape[1]
                ring[i, k % size] = applied
                late = k - delay[i]
                actuated = ring[i, late % size] if late >= 0 else 0.0
                dmean = 0.0
                for j in range(nsub):
                    dmean += block_dist[j, b]
                for c in range(nx):
                    state_out[i, k, c] = xs[c, b]
                signals[OUTPUT, i, k] = y
                signals[REFERENCE, i, k] = r
                signals[ERROR, i, k] = e
                signals[SLIDING, i, k] = s
                signals[CONTROL, i, k] = u
                signals[CONTROL_EQ, i, k] = u_eq
                signals[CONTROL_SW, i, k] = u_sw
                signals[APPLIED, i, k] = actuated
                signals[DISTURBANCE, i, k] = dmean / nsub
                signals[ERROR_RATE, i, k] = e_dot if vi >= 0 else np.nan
                if np.abs(applied) < RUNAWAY:
                    command[b] = actuated
                else:
                    _drop(b, i, k, xs, command, valid, alive)
                    ended = True
            if kind == TANK:
                advance(tank_step, xs, command, block_dist, nsub, k * nsub, h, p, live)
            elif kind == CARTPOLE:
                for b in range(live):
                    cartpole_channel(xs, b, p)
                advance(cartpole_step, xs, command, block_dist, nsub, k * nsub, h, p, live)
            else:
                advance(vdp_step, xs, command, block_dist, nsub, k * nsub, h, p, live)
            for b in range(live):
                if alive[rows[b]]:
                    for c in range(nx):
                        if not np.abs(xs[c, b]) < RUNAWAY:
                            _drop(b, rows[b], k, xs, command, valid, alive)
                            ended = True
                            break
                # a cart that comes within the margin of its track's end leaves the run
                if kind == CARTPOLE and alive[rows[b]]:
                    if np.abs(xs[0, b]) >= track[rows[b]] - track_margin:
                        left[rows[b]] = True
                        _drop(b, rows[b], k, xs, command, valid, alive)
                        ended = True
        return live

    return run_chunk


@numba.njit(cache=True, inline="always")
def _drop(b, i, k, xs, command, valid, alive):
    """Run ``i`` (slot ``b``) ran away in period ``k``: its samples end there; zeroed, it
    steps harmlessly to the period's end, then leaves its slot."""
    valid[i] = k + 1
    alive[i] = False
    command[b] = 0.0
    for c in range(xs.shape[0]):
        xs[c, b] = 0.0


@numba.njit(cache=True, inline="always")
def _compact(live, rows, xs, z, w, command, p, alive):
    """Close the gaps ended runs leave in the first ``live`` slots, in order; the number of
    slots still in use."""
    kept = 0
    for b in range(live):
        if alive[rows[b]]:
            if kept != b:
                rows[kept], z[kept], w[kept], command[kept] = rows[b], z[b], w[b], command[b]
                for c in range(xs.shape[0]):
                    xs[c, kept] = xs[c, b]
                for c in range(p.shape[0]):
                    p[c, kept] = p[c, b]
            kept += 1
    return kept


# the closed loop of each plant kind; the law's model must be the plant's own kind or
# NO_MODEL (a PID), see smcsim.sim.fused.supported
_compile_loop = numba.njit(cache=True, error_model="numpy", nogil=True)
run_cartpole = _compile_loop(_closed_loop(CARTPOLE))
run_tank = _compile_loop(_closed_loop(TANK))
run_vdp = _compile_loop(_closed_loop(VDP))
RUN_CHUNK = {CARTPOLE: run_cartpole, TANK: run_tank, VDP: run_vdp}


@numba.njit(cache=True, error_model="numpy")
def replay_cartpole_forces(
    forces, rows, control_period, substeps, physics_step, track_end, energy_tolerance
):
    """Open-loop force sequences ``forces`` ``(n, periods)`` (N, clipped to each plant's
    force limit) on the true cart-poles of ``rows`` ``(n, 8)``: cart mass, pole mass, centre
    of mass, hinge inertia, gravity, hinge damping, force limit, slider friction (columns
    of :class:`smcsim.study.pump_limit._Plants`), each from hanging at rest; per run the
    time upright energy (within ``energy_tolerance`` m g l) is first reached before the cart
    reaches ``track_end`` (NaN: never), the highest energy and the cart's largest excursion
    until then, and whether the cart reached ``track_end`` first.
    :func:`smcsim.study.pump_limit.replay` is its numpy reference, term for term."""
    n, periods = forces.shape
    time_s = np.full(n, np.nan)
    max_energy = np.full(n, -2.0)
    max_cart = np.zeros(n)
    hit = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        cart, m, com, inertia, gravity, damping, force, friction = (
            rows[i, 0],
            rows[i, 1],
            rows[i, 2],
            rows[i, 3],
            rows[i, 4],
            rows[i, 5],
            rows[i, 6],
            rows[i, 7],
        )
        total, ml, mgl = cart + m, m * com, m * gravity * com
        x, x_dot, theta, theta_dot = 0.0, 0.0, np.pi, 0.0
        for k in range(periods):
            u = min(max(forces[i, k], -force), force)
            for _ in range(substeps):
                s, c = np.sin(theta), np.cos(theta)
                den = total * inertia - (ml * c) ** 2
                torque = mgl * s - damping * theta_dot
                if abs(x_dot) > 1e-9:
                    applied = u - friction * np.sign(x_dot)
                else:
                    hold = ml * c * torque / inertia - ml * theta_dot**2 * s
                    applied = u + min(max(hold - u, -friction), friction)
                push = applied + ml * theta_dot**2 * s
                x_dot = x_dot + physics_step * (inertia * push - ml * c * torque) / den
                theta_dot = theta_dot + physics_step * (total * torque - ml * c * push) / den
                x = x + physics_step * x_dot
                theta = theta + physics_step * theta_dot
                max_cart[i] = max(max_cart[i], abs(x))
                if abs(x) >= track_end:
                    hit[i] = True
            energy = (0.5 * inertia * theta_dot**2 + mgl * (np.cos(theta) - 1.0)) / mgl
            max_energy[i] = max(max_energy[i], energy)
            if not hit[i] and energy >= -energy_tolerance:
                time_s[i] = (k + 1) * control_period
                break
    return time_s, max_energy, max_cart, hit


# ----------------------------------------------------------------------------- swing-up
# The swing-up controller of smcsim.control.swingup, one run at a time: its per-run
# parameters (the controller's model first, as MODEL_COLUMNS[CARTPOLE], so the energy and
# force helpers read them like a model row) and its state, by name.
SWING_COLUMNS = (
    *MODEL_COLUMNS[CARTPOLE],
    "force_limit",
    "track_limit",  # inf: an unlimited track
    "slider_damping",
    "energy_gain",
    "accel_fraction",
    "cart_kx",
    "cart_kv",
    "track_margin",
    "energy_margin",
    "rate_deadband",
    "capture_brake",
    "lean_kx",
    "lean_kv",
    "lean_ki",
    "lean_max",
    "lean_zone",
    "brake_lean",
    "capture_lean",
    "capture_angle",
    "release_angle",
    "balance_angle",
    "balance_rate",
    "energy_observer",
    "capture_lqr",
    "capture_k0",
    "capture_k1",
    "capture_k2",
    "capture_k3",
    "balance_lqr",  # 1: the balance law is the cart-pole LQR of the balance_* gains
    "balance_k0",
    "balance_k1",
    "balance_k2",
    "balance_k3",
    "balance_ki",
    "balance_aw_lo",
    "balance_aw_hi",
)
SWING_STATE = (
    "integral",
    "mode",
    "energy",
    "rate_sign",
    "loss",
    "swept",
    "cart_integral",
    "cart_rate",
    "weight",
    "twist",
)
_SW = {name: j for j, name in enumerate(SWING_COLUMNS)}
(
    SW_FORCE,
    SW_TRACK,
    SW_SLIDER,
    SW_EGAIN,
    SW_AFRAC,
    SW_CKX,
    SW_CKV,
    SW_MARGIN,
    SW_EMARGIN,
    SW_DEADBAND,
    SW_CBRAKE,
    SW_LKX,
    SW_LKV,
    SW_LKI,
    SW_LMAX,
    SW_LZONE,
    SW_BLEAN,
    SW_CLEAN,
    SW_CANGLE,
    SW_RANGLE,
    SW_BANGLE,
    SW_BRATE,
    SW_OBSERVER,
    SW_CLQR,
    SW_CK,
) = (_SW[name] for name in SWING_COLUMNS[6:31])
SW_BLQR, SW_BK, SW_BKI, SW_BLO, SW_BHI = (
    _SW[name]
    for name in ("balance_lqr", "balance_k0", "balance_ki", "balance_aw_lo", "balance_aw_hi")
)
ST_Z, ST_MODE, ST_E, ST_RSIGN, ST_LOSS, ST_SWEPT, ST_XI, ST_XRATE, ST_WEIGHT, ST_W = range(10)
SWING_MODE, CAPTURE_MODE, BALANCE_MODE = 0.0, 1.0, 2.0


@numba.njit(cache=True, inline="always")
def _a_max(sw, i):
    return sw[i, SW_AFRAC] * sw[i, SW_FORCE] / (sw[i, CP_CART] + sw[i, CP_POLE])


@numba.njit(cache=True, inline="always")
def _overrun(sw, i, x, x_dot, margin):
    """Whether full braking would stop the cart within ``margin`` of an end."""
    stop = x + x_dot * np.abs(x_dot) / (2.0 * _a_max(sw, i))
    return np.abs(stop) > sw[i, SW_TRACK] - margin and x * x_dot > 0.0


@numba.njit(cache=True, inline="always")
def _lean(sw, i, x, x_dot, push):
    """The balance law's lean reference for the outer loop's ``push`` (rad)."""
    lean_max = sw[i, SW_LMAX]
    lean = -min(max(push, -lean_max), lean_max)
    room = max(sw[i, SW_TRACK] - sw[i, SW_MARGIN] - np.abs(x), 1e-3)
    need = np.arctan(x_dot**2 / (2.0 * sw[i, CP_GRAVITY] * room))
    if x * x_dot > 0.0 and need > lean_max and sw[i, SW_BLEAN] > lean_max:
        return -np.sign(x) * min(need, sw[i, SW_BLEAN])
    return lean


@numba.njit(cache=True, inline="always")
def swingup_row(i, y, y_dot, x, x_dot, sw, st, laws, nominal, input_sign, period):
    """One control period of the swing-up controller for run ``i`` (measured ``theta = y``,
    its rate, the cart's position and velocity): ``(force, u_eq, u_sw, s, mode)``, its
    state ``st[i]`` advanced in place. ``sw``: the per-run :data:`SWING_COLUMNS`;
    ``laws``, ``nominal``: the balance law's law table and model rows (a theta law of
    :func:`law_row`) unless ``balance_lqr``. The arithmetic is
    :meth:`smcsim.control.swingup.SwingUpController.step`'s, term for term
    (``tests/control/test_swingup_compiled.py``)."""
    theta = np.pi - np.mod(np.pi - y, 2.0 * np.pi)
    theta_dot = y_dot
    before = st[i, ST_MODE]
    mode = before
    # the mode of this period, and the lean the capture holds
    if mode == SWING_MODE and np.abs(theta) < sw[i, SW_CANGLE]:
        mode = CAPTURE_MODE
    captured = _lean(sw, i, x, x_dot, sw[i, SW_CLEAN] * (sw[i, SW_LKX] * x + sw[i, SW_LKV] * x_dot))
    settled = np.abs(theta - captured) < sw[i, SW_BANGLE] and np.abs(theta_dot) < sw[i, SW_BRATE]
    if mode == CAPTURE_MODE and settled:
        mode = BALANCE_MODE
    if np.abs(theta) > sw[i, SW_RANGLE]:
        mode = SWING_MODE
    if mode == CAPTURE_MODE and sw[i, SW_CBRAKE] > 0.0:
        if _overrun(sw, i, x, x_dot, sw[i, SW_CBRAKE]):
            mode = SWING_MODE
    balancing = mode != SWING_MODE
    # the lean loop that centres the cart, integrating only near the centre
    xi = st[i, ST_XI] if mode == BALANCE_MODE else 0.0
    push = sw[i, SW_LKX] * x + sw[i, SW_LKV] * x_dot + sw[i, SW_LKI] * xi
    held = (np.abs(push) >= sw[i, SW_LMAX] and push * x > 0.0) or np.abs(x) > sw[i, SW_LZONE]
    if mode == BALANCE_MODE and not held:
        xi = xi + x * period
    theta_ref = _lean(sw, i, x, x_dot, push) if mode == BALANCE_MODE else captured
    fresh = before == SWING_MODE  # the balance law starts afresh on capture
    z_in = 0.0 if fresh else st[i, ST_Z]
    w_in = 0.0 if fresh else st[i, ST_W]
    if sw[i, SW_BLQR] > 0.5:  # the full-state LQR centres the cart itself
        k_i = sw[i, SW_BKI]
        u = (
            -(
                sw[i, SW_BK] * x
                + sw[i, SW_BK + 1] * theta
                + sw[i, SW_BK + 2] * x_dot
                + sw[i, SW_BK + 3] * theta_dot
            )
            - k_i * z_in
        )
        u_eq, u_sw, s = u, 0.0, np.nan
        z_new = next_integral(z_in, x, period, u, -np.sign(k_i), sw[i, SW_BLO], sw[i, SW_BHI])
        if k_i == 0.0:
            z_new = 0.0
        w_new = w_in
    else:
        e, e_dot = theta_ref - theta, -theta_dot
        u, u_eq, u_sw, s, direction = law_row(
            cartpole_affine,
            CARTPOLE,
            theta,
            theta_dot,
            e,
            e_dot,
            z_in,
            w_in,
            0.0,
            0.0,
            laws,
            nominal,
            i,
            2,
            input_sign,
        )
        z_new = next_integral(z_in, e, period, u, direction, laws[i, AW_LO], laws[i, AW_HI])
        w_new = next_twist(w_in, s, period, u, direction, laws, i)
    # the sign of theta' flips only once theta' leaves the dead band
    rate_sign = np.sign(theta_dot) if np.abs(theta_dot) > sw[i, SW_DEADBAND] else st[i, ST_RSIGN]
    weight = theta_dot * np.cos(theta)
    # the energy the pump drives to 0, from the model or the parameter-free observer
    cart, pole, com = sw[i, CP_CART], sw[i, CP_POLE], sw[i, CP_COM]
    gravity = sw[i, CP_GRAVITY]
    hinge = sw[i, CP_INERTIA] + pole * com * com
    mgl = pole * gravity * com
    model_e = 0.5 * hinge * theta_dot**2 + mgl * (np.cos(theta) - 1.0)
    observed, loss, swept = st[i, ST_E], st[i, ST_LOSS], st[i, ST_SWEPT]
    if sw[i, SW_OBSERVER] < 0.5:
        energy = model_e - sw[i, SW_EMARGIN] * mgl
    else:
        mean_weight = 0.5 * (st[i, ST_WEIGHT] + weight)
        previous = observed - (x_dot - st[i, ST_XRATE]) * mean_weight / gravity
        swinging = before == SWING_MODE and mode == SWING_MODE
        last = st[i, ST_RSIGN]
        apex = rate_sign != last and last != 0.0 and swinging and not np.isnan(previous)
        if apex and swept > 1.0:
            missed = previous - model_e / mgl
            loss = min(max(loss + 0.7 * missed / swept, 0.0), 1.0)
        if apex or np.isnan(previous) or not swinging:
            observed, swept = model_e / mgl, 0.0
        else:
            observed = previous
        energy = (observed - sw[i, SW_EMARGIN]) * mgl
    # the pump's cart acceleration, and the force that gives it on the model
    a_max = _a_max(sw, i)
    direction = np.sign(rate_sign * np.cos(theta))
    if direction == 0.0:
        direction = 1.0  # kick off from rest
    pump = min(max(sw[i, SW_EGAIN] * energy * direction, -a_max), a_max)
    accel = min(max(pump - sw[i, SW_CKX] * x - sw[i, SW_CKV] * x_dot, -a_max), a_max)
    if _overrun(sw, i, x, x_dot, sw[i, SW_MARGIN]):  # heading for an end: brake
        accel = -np.sign(x_dot) * a_max
    sn, cs = np.sin(theta), np.cos(theta)
    mlc = pole * com * cs
    den = (cart + pole) * hinge - mlc**2
    torque = mgl * sn - sw[i, CP_DAMPING] * theta_dot
    swing = (accel * den + mlc * torque) / hinge - pole * com * sn * theta_dot**2
    law, law_eq, law_sw = u, u_eq, u_sw
    if sw[i, SW_CLQR] > 0.5 and mode == CAPTURE_MODE:
        law = -(
            sw[i, SW_CK] * x
            + sw[i, SW_CK + 1] * theta
            + sw[i, SW_CK + 2] * x_dot
            + sw[i, SW_CK + 3] * theta_dot
        )
        law_eq, law_sw = law, 0.0
    damping = sw[i, SW_SLIDER] * x_dot
    limit = sw[i, SW_FORCE]
    command = (law if balancing else swing) + damping
    force = min(max(command, -limit), limit)
    u_eq_out = (law_eq if balancing else swing) + damping
    u_sw_out = law_sw if balancing else 0.0
    s_out = s if balancing else np.nan
    if sw[i, SW_OBSERVER] > 0.5:  # the losses over the coming period
        observed = observed - loss * theta_dot**2 * period
        swept = swept + theta_dot**2 * period
    st[i, ST_Z] = z_new if balancing else 0.0
    st[i, ST_MODE] = mode
    st[i, ST_E] = observed
    st[i, ST_RSIGN] = rate_sign
    st[i, ST_LOSS] = loss
    st[i, ST_SWEPT] = swept
    st[i, ST_XI] = xi
    st[i, ST_XRATE] = x_dot
    st[i, ST_WEIGHT] = weight
    st[i, ST_W] = w_new if balancing else 0.0
    return force, u_eq_out, u_sw_out, s_out, mode


@numba.njit(cache=True)
def swingup_batch(y, y_dot, plant_state, sw, st, laws, nominal, input_sign, period, out):
    """:func:`swingup_row` for every run: ``(force, u_eq, u_sw, s, mode)`` in the rows of
    ``out (5, n)``, ``st (n, len(SWING_STATE))`` advanced in place."""
    for i in range(y.shape[0]):
        out[0, i], out[1, i], out[2, i], out[3, i], out[4, i] = swingup_row(
            i,
            y[i],
            y_dot[i],
            plant_state[i, 0],
            plant_state[i, 2],
            sw,
            st,
            laws,
            nominal,
            input_sign,
            period,
        )
