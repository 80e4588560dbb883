"""The swing-up planner compiled: box-constrained iLQR on the controller's cart-pole model
from a grid of bang-bang first guesses (or, near hanging at rest, from the plan made
there), and the time-varying LQR that tracks its plan (the Python reference, batched
over runs, is :mod:`smcsim.control.planning`).

A plan is ``N`` forces held over control periods; the model steps each period as
``nsub`` steps of MuJoCo's Euler integrator on the frictionless cart-pole (the twin's
step without friction, disturbance or motor gain), its joints' viscous damping implicit.
A model row ``q`` holds :data:`PLAN_MODEL`, a cost row ``c`` :data:`PLAN_COST` (see
:class:`smcsim.control.planning.PlanCost` for the cost they state). States are
``(x, theta, x', theta')``, ``theta`` unwrapped from the plan's start.
"""

from __future__ import annotations

import numpy as np

from smcsim.kernels._cache import jit

PLAN_MODEL = (
    "cart_mass",
    "pole_mass",
    "pole_inertia",
    "pole_com",
    "gravity",
    "hinge_damping",
    "slider_damping",
)
PLAN_COST = ("upright", "cart", "cart_rate", "pole_rate", "effort", "track", "force", "room")
C_UP, C_X, C_V, C_W, C_U, C_TRACK, C_FORCE, C_ROOM = range(len(PLAN_COST))

# the regularisation of the control's curvature: first, least, and the largest tried
MU_START, MU_MIN, MU_MAX = 1e-6, 1e-9, 1e6
LINE_SEARCH_STEPS = 10


@jit(inline="always")
def period_step(x, theta, x_dot, theta_dot, u, q, nsub, h):
    """The state after one control period of force ``u`` (N), ``nsub`` Euler steps of
    ``h`` s: :func:`smcsim.kernels.cartpole.cartpole_step` without friction."""
    cart, pole, inertia, com = q[0], q[1], q[2], q[3]
    gravity, hinge_damping, slider_damping = q[4], q[5], q[6]
    ml = pole * com
    a11 = cart + pole + h * slider_damping
    a22 = inertia + pole * com * com + h * hinge_damping
    for _ in range(nsub):
        s, c = np.sin(theta), np.cos(theta)
        f_slider = u - slider_damping * x_dot + ml * s * theta_dot * theta_dot
        f_hinge = -hinge_damping * theta_dot + ml * gravity * s
        a12 = ml * c
        det = a11 * a22 - a12 * a12
        x_dot = x_dot + h * (a22 * f_slider - a12 * f_hinge) / det
        theta_dot = theta_dot + h * (a11 * f_hinge - a12 * f_slider) / det
        x = x + h * x_dot
        theta = theta + h * theta_dot
    return x, theta, x_dot, theta_dot


@jit(inline="always")
def wrapped(theta):
    """``theta`` wrapped to ``(-pi, pi]``."""
    return np.pi - np.mod(np.pi - theta, 2.0 * np.pi)


@jit(inline="always")
def stage_cost(x, theta, x_dot, theta_dot, u, c, dt):
    """The cost of one period at state ``(x, theta, x', theta')`` under force ``u``."""
    over = max(np.abs(x) - c[C_ROOM], 0.0)
    effort = u / c[C_FORCE]
    return dt * (
        c[C_UP] * (1.0 - np.cos(theta))
        + 0.5
        * (
            c[C_X] * x * x
            + c[C_V] * x_dot * x_dot
            + c[C_W] * theta_dot * theta_dot
            + c[C_U] * effort * effort
            + c[C_TRACK] * over * over
        )
    )


@jit(inline="always")
def terminal_cost(x, theta, x_dot, theta_dot, terminal):
    """``e' P e / 2`` of the state's offset ``e`` from upright at rest at the centre
    (``theta`` wrapped), ``P`` the infinite-horizon LQR's cost to go."""
    e = np.array([x, wrapped(theta), x_dot, theta_dot])
    return 0.5 * (e @ (terminal @ e))


@jit()
def rollout(s0, us, q, c, nsub, h, terminal, traj, a=None, b=None):
    """The states ``traj (N + 1, 4)`` from ``s0`` under forces ``us (N,)`` (each clipped to
    the force limit first, in place), and their cost; with ``a (N, 4, 4)`` and ``b (N, 4)``
    the period map's Jacobians along them too (:func:`jacobians`, in the same pass: the
    dynamics evaluated once)."""
    x, theta, x_dot, theta_dot = s0[0], s0[1], s0[2], s0[3]
    force = c[C_FORCE]
    dt = nsub * h
    cost = 0.0
    n = us.size
    for k in range(n):
        u = min(max(us[k], -force), force)
        us[k] = u
        traj[k, 0], traj[k, 1], traj[k, 2], traj[k, 3] = x, theta, x_dot, theta_dot
        cost += stage_cost(x, theta, x_dot, theta_dot, u, c, dt)
        if a is None:
            x, theta, x_dot, theta_dot = period_step(x, theta, x_dot, theta_dot, u, q, nsub, h)
        else:
            x, theta, x_dot, theta_dot = period_jacobian(
                x, theta, x_dot, theta_dot, u, q, nsub, h, a[k], b[k]
            )
    traj[n, 0], traj[n, 1], traj[n, 2], traj[n, 3] = x, theta, x_dot, theta_dot
    return cost + terminal_cost(x, theta, x_dot, theta_dot, terminal)


@jit()
def guess_cost(s0, us, q, c, nsub, h, terminal, bound):
    """:func:`rollout`'s cost of forces ``us`` without their states, or ``inf`` once the
    cost so far reaches ``bound``: every term of the cost is >= 0, so such a first guess
    cannot cost less than ``bound``."""
    x, theta, x_dot, theta_dot = s0[0], s0[1], s0[2], s0[3]
    force = c[C_FORCE]
    dt = nsub * h
    cost = 0.0
    for k in range(us.size):
        u = min(max(us[k], -force), force)
        cost += stage_cost(x, theta, x_dot, theta_dot, u, c, dt)
        if cost >= bound:
            return np.inf
        x, theta, x_dot, theta_dot = period_step(x, theta, x_dot, theta_dot, u, q, nsub, h)
    cost += terminal_cost(x, theta, x_dot, theta_dot, terminal)
    return np.inf if cost >= bound else cost


@jit(inline="always")
def period_jacobian(x, theta, x_dot, theta_dot, u, q, nsub, h, a, b):
    """The Jacobian of :func:`period_step` at ``(x, theta, x', theta')`` and ``u``, by the
    state into ``a (4, 4)`` and by the force into ``b (4,)``: each Euler step's own
    Jacobian, in closed form, multiplied along the period (forward mode). Returns the
    state after the period, :func:`period_step`'s to the bit."""
    cart, pole, inertia, com = q[0], q[1], q[2], q[3]
    gravity, hinge_damping, slider_damping = q[4], q[5], q[6]
    ml = pole * com
    mlg = ml * gravity
    a11 = cart + pole + h * slider_damping
    a22 = inertia + pole * com * com + h * hinge_damping
    phi = np.zeros((4, 5))  # d(state) / d(state0, u): the identity and no force yet
    for i in range(4):
        phi[i, i] = 1.0
    row_v = np.empty(5)
    row_w = np.empty(5)
    new = np.empty((4, 5))
    for _ in range(nsub):
        s, c = np.sin(theta), np.cos(theta)
        f_slider = u - slider_damping * x_dot + ml * s * theta_dot * theta_dot
        f_hinge = -hinge_damping * theta_dot + mlg * s
        a12 = ml * c
        det = a11 * a22 - a12 * a12
        acc_x = (a22 * f_slider - a12 * f_hinge) / det
        acc_t = (a11 * f_hinge - a12 * f_slider) / det
        # the partials of this step's accelerations by (theta, x', theta', u)
        d_det = 2.0 * a12 * ml * s  # by theta
        ds_t, ds_v, ds_w = ml * c * theta_dot * theta_dot, -slider_damping, 2.0 * ml * s * theta_dot
        dh_t, dh_w = mlg * c, -hinge_damping
        da12 = -ml * s
        nx_t = a22 * ds_t - da12 * f_hinge - a12 * dh_t
        nt_t = a11 * dh_t - da12 * f_slider - a12 * ds_t
        ax_t = (nx_t - acc_x * d_det) / det
        at_t = (nt_t - acc_t * d_det) / det
        ax_v, at_v = a22 * ds_v / det, -a12 * ds_v / det
        ax_w = (a22 * ds_w - a12 * dh_w) / det
        at_w = (a11 * dh_w - a12 * ds_w) / det
        ax_u, at_u = a22 / det, -a12 / det
        # the step: x'' and theta'' at this state, then x' and theta' (semi-implicit)
        for j in range(5):
            dv = ax_t * phi[1, j] + ax_v * phi[2, j] + ax_w * phi[3, j]
            dw = at_t * phi[1, j] + at_v * phi[2, j] + at_w * phi[3, j]
            if j == 4:
                dv += ax_u
                dw += at_u
            row_v[j] = phi[2, j] + h * dv
            row_w[j] = phi[3, j] + h * dw
        for j in range(5):
            new[0, j] = phi[0, j] + h * row_v[j]
            new[1, j] = phi[1, j] + h * row_w[j]
            new[2, j] = row_v[j]
            new[3, j] = row_w[j]
        phi[:, :] = new
        # period_step's own arithmetic, so that a rollout may take its states from here
        x_dot = x_dot + h * (a22 * f_slider - a12 * f_hinge) / det
        theta_dot = theta_dot + h * (a11 * f_hinge - a12 * f_slider) / det
        x = x + h * x_dot
        theta = theta + h * theta_dot
    for i in range(4):
        for j in range(4):
            a[i, j] = phi[i, j]
        b[i] = phi[i, 4]
    return x, theta, x_dot, theta_dot


@jit()
def jacobians(traj, us, q, nsub, h, a, b):
    """The period map's Jacobians along a trajectory: ``a (N, 4, 4)`` by the state and
    ``b (N, 4)`` by the force (:func:`period_jacobian`)."""
    for k in range(us.size):
        period_jacobian(
            traj[k, 0], traj[k, 1], traj[k, 2], traj[k, 3], us[k], q, nsub, h, a[k], b[k]
        )


@jit()
def backward(traj, us, a, b, c, dt, terminal, mu, clamp, feedforward, gain):
    """One backward pass of iLQR along ``(traj, us)``: the step ``feedforward (N,)`` and
    the feedback ``gain (N, 4)`` of each period (``clamp``: a step that would leave the
    force limit is cut to it, its feedback 0; without, the time-varying LQR of the cost's
    quadratic model). ``mu`` is added to the control's curvature. False where a curvature
    is not positive (a larger ``mu`` is needed). Written out on 4 x 4 arrays (numba's
    small matrix products allocate)."""
    n = us.size
    force = c[C_FORCE]
    e = np.array([traj[n, 0], wrapped(traj[n, 1]), traj[n, 2], traj[n, 3]])
    vx = np.zeros(4)
    vxx = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            vxx[i, j] = terminal[i, j]
            vx[i] += terminal[i, j] * e[j]
    lx = np.zeros(4)
    lxx = np.zeros(4)  # diagonal
    vb = np.zeros(4)
    qx = np.zeros(4)
    qux = np.zeros(4)
    va = np.zeros((4, 4))  # V'' A
    qxx = np.zeros((4, 4))
    fb = np.zeros(4)
    for k in range(n - 1, -1, -1):
        x, theta, x_dot, theta_dot = traj[k, 0], traj[k, 1], traj[k, 2], traj[k, 3]
        u = us[k]
        over = np.abs(x) - c[C_ROOM]
        lx[0] = dt * c[C_X] * x
        lxx[0] = dt * c[C_X]
        if over > 0.0:
            lx[0] += dt * c[C_TRACK] * over * np.sign(x)
            lxx[0] += dt * c[C_TRACK]
        lx[1] = dt * c[C_UP] * np.sin(theta)
        lxx[1] = dt * c[C_UP] * np.cos(0.5 * theta) ** 2  # Gauss-Newton: never negative
        lx[2] = dt * c[C_V] * x_dot
        lxx[2] = dt * c[C_V]
        lx[3] = dt * c[C_W] * theta_dot
        lxx[3] = dt * c[C_W]
        lu = dt * c[C_U] * u / (force * force)
        luu = dt * c[C_U] / (force * force)
        ak, bk = a[k], b[k]
        qu = lu
        quu = luu + mu
        for i in range(4):
            vb[i] = 0.0
            for j in range(4):
                vb[i] += vxx[i, j] * bk[j]
            qu += bk[i] * vx[i]
            quu += bk[i] * vb[i]
        for i in range(4):
            for j in range(4):
                acc = 0.0
                for m in range(4):
                    acc += vxx[i, m] * ak[m, j]
                va[i, j] = acc
        for j in range(4):
            acc_x = lx[j]
            acc_u = 0.0
            for i in range(4):
                acc_x += ak[i, j] * vx[i]
                acc_u += vb[i] * ak[i, j]
            qx[j] = acc_x
            qux[j] = acc_u
            for m in range(4):
                acc = 0.0
                for i in range(4):
                    acc += ak[i, j] * va[i, m]
                qxx[j, m] = acc
            qxx[j, j] += lxx[j]
        if not quu > 0.0:
            return False
        step = -qu / quu
        for j in range(4):
            fb[j] = -qux[j] / quu
        if clamp and (u + step > force or u + step < -force):
            step = (force if u + step > force else -force) - u
            for j in range(4):
                fb[j] = 0.0
        feedforward[k] = step
        for j in range(4):
            gain[k, j] = fb[j]
            vx[j] = qx[j] + fb[j] * (quu * step) + fb[j] * qu + qux[j] * step
        for i in range(4):
            for j in range(4):
                vxx[i, j] = qxx[i, j] + quu * fb[i] * fb[j] + fb[i] * qux[j] + qux[i] * fb[j]
        for i in range(4):
            for j in range(i + 1, 4):
                mean = 0.5 * (vxx[i, j] + vxx[j, i])
                vxx[i, j] = mean
                vxx[j, i] = mean
    return True


@jit()
def ilqr(s0, us, q, c, nsub, h, terminal, max_iter, tol, traj, gain, first_step):
    """Box-constrained iLQR from forces ``us`` (improved in place, ``traj`` their states,
    ``gain (N, 4)`` the feedback of the backward pass the last accepted step came from,
    about which the new plan is that feedback's closed loop): backward pass, then a line
    search on the step (``first_step``, then halved up to :data:`LINE_SEARCH_STEPS`
    times) that keeps the first improvement; stops when an iteration improves the cost by
    less than ``tol`` relative, after ``max_iter``, or when no step improves it at the
    largest regularisation. Returns ``(cost, iterations, the last step accepted)``
    (``first_step`` where none was)."""
    n = us.size
    dt = nsub * h
    a = np.empty((n, 4, 4))
    b = np.empty((n, 4))
    cost = rollout(s0, us, q, c, nsub, h, terminal, traj, a, b)
    stale = False  # the Jacobians are of traj until a step is accepted
    feedforward = np.zeros(n)
    step_gain = np.zeros((n, 4))
    trial = np.empty((n + 1, 4))
    trial_us = np.empty(n)
    mu = MU_START
    iterations = 0
    accepted = first_step
    while iterations < max_iter:
        iterations += 1
        if stale:
            jacobians(traj, us, q, nsub, h, a, b)
            stale = False
        if not backward(traj, us, a, b, c, dt, terminal, mu, True, feedforward, step_gain):
            mu *= 10.0
            if mu > MU_MAX:
                break
            continue
        alpha = first_step
        found = False
        trial_cost = cost
        for _ in range(LINE_SEARCH_STEPS):
            trial_cost = forward(
                s0,
                us,
                traj,
                feedforward,
                step_gain,
                alpha,
                q,
                c,
                nsub,
                h,
                terminal,
                trial,
                trial_us,
            )
            if trial_cost < cost:
                found = True
                break
            alpha *= 0.5
        if not found:
            mu *= 10.0
            if mu > MU_MAX:
                break
            continue
        gain_rel = (cost - trial_cost) / max(np.abs(cost), 1e-300)
        cost = trial_cost
        traj[:] = trial
        us[:] = trial_us
        gain[:] = step_gain
        stale = True
        accepted = alpha
        mu = max(mu / 3.0, MU_MIN)
        if gain_rel < tol:
            break
    return cost, iterations, accepted


@jit()
def forward(s0, us, traj, feedforward, gain, alpha, q, c, nsub, h, terminal, out, out_us):
    """The forces ``out_us`` and states ``out`` of the step ``alpha`` of a backward pass
    (feedback on the offset from ``traj``, each force clipped), and their cost."""
    n = us.size
    force = c[C_FORCE]
    dt = nsub * h
    x, theta, x_dot, theta_dot = s0[0], s0[1], s0[2], s0[3]
    cost = 0.0
    for k in range(n):
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = x, theta, x_dot, theta_dot
        u = us[k] + alpha * feedforward[k]
        u += gain[k, 0] * (x - traj[k, 0]) + gain[k, 1] * (theta - traj[k, 1])
        u += gain[k, 2] * (x_dot - traj[k, 2]) + gain[k, 3] * (theta_dot - traj[k, 3])
        u = min(max(u, -force), force)
        out_us[k] = u
        cost += stage_cost(x, theta, x_dot, theta_dot, u, c, dt)
        x, theta, x_dot, theta_dot = period_step(x, theta, x_dot, theta_dot, u, q, nsub, h)
    out[n, 0], out[n, 1], out[n, 2], out[n, 3] = x, theta, x_dot, theta_dot
    return cost + terminal_cost(x, theta, x_dot, theta_dot, terminal)


@jit()
def bang_bang(start, force, us):
    """The forces of a first guess ``start = (sign, k1, k2, k3)``: ``sign F`` for periods
    ``[0, k1)``, ``-sign F`` for ``[k1, k2)``, ``sign F`` for ``[k2, k3)``, 0 after."""
    sign, k1, k2, k3 = start[0], int(start[1]), int(start[2]), int(start[3])
    for k in range(us.size):
        if k < k1:
            us[k] = sign * force
        elif k < k2:
            us[k] = -sign * force
        elif k < k3:
            us[k] = sign * force
        else:
            us[k] = 0.0


@jit()
def plan_one(s0, q, c, nsub, h, terminal, starts, keep, max_iter, tol, us, traj, gain):
    """The plan from ``s0``: every first guess of ``starts (S, 4)`` rolled out, iLQR from
    the ``keep`` cheapest (ties to the earlier), the cheapest result kept in ``us``,
    ``traj``, and its tracking ``gain`` (:func:`backward` unclamped). Returns its cost.
    A guess is rolled out only as long as it could still be among the ``keep`` cheapest
    so far (:func:`guess_cost`): the same ``keep`` are found."""
    n = us.size
    count = starts.shape[0]
    kept = min(keep, count)
    costs = np.empty(count)
    cheapest = np.full(kept, np.inf)  # the kept cheapest costs so far, ascending
    for j in range(count):
        bang_bang(starts[j], c[C_FORCE], us)
        cost = guess_cost(s0, us, q, c, nsub, h, terminal, cheapest[kept - 1])
        costs[j] = cost
        if cost < cheapest[kept - 1]:
            i = kept - 1
            while i > 0 and cheapest[i - 1] > cost:
                cheapest[i] = cheapest[i - 1]
                i -= 1
            cheapest[i] = cost
    order = np.argsort(costs, kind="mergesort")
    best = np.inf
    best_us = np.zeros(n)
    trial = np.empty(n)
    for j in range(kept):
        bang_bang(starts[order[j]], c[C_FORCE], trial)
        cost, _, _ = ilqr(s0, trial, q, c, nsub, h, terminal, max_iter, tol, traj, gain, 1.0)
        if cost < best:
            best = cost
            best_us[:] = trial
    us[:] = best_us
    tracking(s0, us, q, c, nsub, h, terminal, traj, gain)
    return best


@jit()
def warm_one(s0, q, c, nsub, h, terminal, warm, max_iter, tol, us, traj, gain):
    """The plan from ``s0`` near the start that ``warm (N,)`` was planned from, that
    start's mirror image its own (hanging at rest at the centre): iLQR from ``warm`` and
    from ``-warm``, the cheaper result (ties to ``warm``) kept in ``us``, ``traj``, and
    its tracking ``gain``. Returns its cost."""
    n = us.size
    best = np.inf
    trial = np.empty(n)
    for sign in (1.0, -1.0):
        for k in range(n):
            trial[k] = sign * warm[k]
        cost, _, _ = ilqr(s0, trial, q, c, nsub, h, terminal, max_iter, tol, traj, gain, 1.0)
        if cost < best:
            best = cost
            us[:] = trial
    tracking(s0, us, q, c, nsub, h, terminal, traj, gain)
    return best


@jit()
def tracking(s0, us, q, c, nsub, h, terminal, traj, gain):
    """The states ``traj`` of the plan ``us`` from ``s0`` and the feedback ``gain`` that
    tracks it (:func:`backward` unclamped, regularised only as far as it must be)."""
    n = us.size
    a = np.empty((n, 4, 4))
    b = np.empty((n, 4))
    rollout(s0, us, q, c, nsub, h, terminal, traj, a, b)
    feedforward = np.empty(n)
    mu = 0.0
    while not backward(traj, us, a, b, c, nsub * h, terminal, mu, False, feedforward, gain):
        mu = MU_START if mu == 0.0 else 10.0 * mu
        if mu > MU_MAX:  # no positive curvature (a non-finite plan): track open loop
            gain[:] = 0.0
            break


@jit(nogil=True)
def plan_batch(s0, q, c, nsub, h, terminal, starts, keep, max_iter, tol, us, traj, gain, cost):
    """:func:`plan_one` for each run: ``s0 (n, 4)``, ``q (n, len(PLAN_MODEL))``, ``c (n,
    len(PLAN_COST))``, ``terminal (n, 4, 4)``; ``us (n, N)``, ``traj (n, N + 1, 4)``,
    ``gain (n, N, 4)`` and ``cost (n,)`` written."""
    for i in range(s0.shape[0]):
        cost[i] = plan_one(
            s0[i],
            q[i],
            c[i],
            nsub,
            h,
            terminal[i],
            starts,
            keep,
            max_iter,
            tol,
            us[i],
            traj[i],
            gain[i],
        )


@jit(nogil=True)
def warm_batch(s0, q, c, nsub, h, terminal, warm, max_iter, tol, us, traj, gain, cost):
    """:func:`warm_one` for each run from the same ``warm (N,)``; arrays as
    :func:`plan_batch`'s."""
    for i in range(s0.shape[0]):
        cost[i] = warm_one(
            s0[i], q[i], c[i], nsub, h, terminal[i], warm, max_iter, tol, us[i], traj[i], gain[i]
        )


@jit(nogil=True)
def replan_batch(s0, q, c, nsub, h, terminal, iterations, us, traj, gain, cost, step):
    """The receding-horizon step of each run: ``iterations`` of :func:`ilqr` from the
    measured state ``s0[i]``, warm-started from ``us[i]`` (the last plan, shifted) and
    with the line search started at ``step[i]``; the plan, its states, its feedback
    (:func:`ilqr`'s ``gain``), cost and the step accepted written in place."""
    for i in range(s0.shape[0]):
        cost[i], _, step[i] = ilqr(
            s0[i],
            us[i],
            q[i],
            c[i],
            nsub,
            h,
            terminal[i],
            iterations,
            0.0,
            traj[i],
            gain[i],
            step[i],
        )
