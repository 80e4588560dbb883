"""The cart-pole compiled: the controller's ``(f, g)`` and accelerations (the algebra of
:mod:`smcsim.plants.cartpole`), the MJCF cart-pole stepped as MuJoCo's Euler integrator
steps it (the analytic twin, :class:`smcsim.plants.twin.CartPoleTwin`: its disturbance
channels and the joints' friction as MuJoCo's solver makes it), and the open-loop force
replay of :func:`smcsim.study.pump_limit.replay`.
"""

from __future__ import annotations

import numpy as np

from smcsim.kernels._cache import jit
from smcsim.kernels.layout import (
    CARTPOLE,
    CP_CART,
    CP_COM,
    CP_DAMPING,
    CP_GRAVITY,
    CP_INERTIA,
    CP_POLE,
    CPP_CHANNEL,
    CPP_FORCE_LIMIT,
    CPP_GAIN,
    CPP_HINGE_D,
    CPP_HINGE_FRICTION,
    CPP_SLIDER_D,
    CPP_SLIDER_DAMPING,
    CPP_SLIDER_FRICTION,
    CPP_TIP,
)

# the joints' friction as MuJoCo's default soft constraint makes it (solref 0.02 s, 1;
# solimp 0.9, 0.95): R / A0 = (1 - 0.9) / 0.9, the reference acceleration -b v with
# b = 2 / (0.95 * 0.02); sweeps of projected Gauss-Seidel over the two joints
FRICTION_SOFT = (1.0 - 0.9) / 0.9
FRICTION_B = 2.0 / (0.95 * 0.02)
FRICTION_SWEEPS = 30


@jit(inline="always")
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


@jit(inline="always")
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


@jit(inline="always")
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


@jit(inline="always")
def _friction(p, b, f_slider, f_hinge, x_dot, theta_dot, m12):
    """The joints' Coulomb friction forces ``(slider N, hinge N m)`` as MuJoCo's solver makes
    them: each joint's frictionloss a soft constraint with the default ``solref (0.02, 1)``
    and ``solimp (0.9, 0.95, ...)``: reference acceleration ``-b v``, ``b = 2 / (0.95 *
    0.02 s)``, regulariser ``R = (1 - 0.9) / 0.9`` times the joint's inverse inertia at
    ``qpos0`` (upright), forces in ``[-mu, mu]`` by projected Gauss-Seidel on the inverse
    inertia ``M(q)^-1`` (damping explicit here, as in MuJoCo's constraint solve), up to
    :data:`FRICTION_SWEEPS` sweeps or a sweep that changes nothing."""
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
        lx0, lt0 = lx, lt
        if mu_x > 0.0:
            res = e_x + (i11 + r_x) * lx + i12 * lt
            lx = min(max(lx - res / (i11 + r_x), -mu_x), mu_x)
        if mu_t > 0.0:
            res = e_t + i12 * lx + (i22 + r_t) * lt
            lt = min(max(lt - res / (i22 + r_t), -mu_t), mu_t)
        if lx == lx0 and lt == lt0:
            break  # a fixed point: every further sweep would leave it (one joint: the 2nd)
    return lx, lt


@jit(inline="always")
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


@jit(error_model="numpy")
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
