"""The swing-up controller compiled (:class:`smcsim.control.swingup.SwingUpController`),
one run at a time: its per-run parameters (the controller's model first, as
``MODEL_COLUMNS[CARTPOLE]``, so the energy and force helpers read them like a model row)
and its state, by name.
"""

from __future__ import annotations

import numpy as np

from smcsim.kernels._cache import jit
from smcsim.kernels.cartpole import cartpole_affine
from smcsim.kernels.laws import law_row, next_cart_integral, next_integral, next_twist, state_lqr
from smcsim.kernels.layout import (
    AW_HI,
    AW_LO,
    CARTPOLE,
    CP_CART,
    CP_COM,
    CP_DAMPING,
    CP_GRAVITY,
    CP_INERTIA,
    CP_POLE,
    MODEL_COLUMNS,
)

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


@jit(inline="always")
def _a_max(sw, i):
    return sw[i, SW_AFRAC] * sw[i, SW_FORCE] / (sw[i, CP_CART] + sw[i, CP_POLE])


@jit(inline="always")
def _overrun(sw, i, x, x_dot, margin):
    """Whether full braking would stop the cart within ``margin`` of an end."""
    stop = x + x_dot * np.abs(x_dot) / (2.0 * _a_max(sw, i))
    return np.abs(stop) > sw[i, SW_TRACK] - margin and x * x_dot > 0.0


@jit(inline="always")
def _lean(sw, i, x, x_dot, push):
    """The balance law's lean reference for the outer loop's ``push`` (rad)."""
    lean_max = sw[i, SW_LMAX]
    lean = -min(max(push, -lean_max), lean_max)
    room = max(sw[i, SW_TRACK] - sw[i, SW_MARGIN] - np.abs(x), 1e-3)
    need = np.arctan(x_dot**2 / (2.0 * sw[i, CP_GRAVITY] * room))
    if x * x_dot > 0.0 and need > lean_max and sw[i, SW_BLEAN] > lean_max:
        return -np.sign(x) * min(need, sw[i, SW_BLEAN])
    return lean


@jit(inline="always")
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
        u = state_lqr(sw, i, SW_BK, k_i, x, theta, x_dot, theta_dot, z_in)
        u_eq, u_sw, s = u, 0.0, np.nan
        z_new = next_cart_integral(z_in, x, period, u, k_i, sw[i, SW_BLO], sw[i, SW_BHI])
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


@jit()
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
