"""A swing-up planned on the model the controller holds: box-constrained iLQR from a grid
of bang-bang first guesses, and the time-varying LQR that tracks the plan.

Why this method. A time-optimal swing-up under a force limit is bang-bang: full force one
way, the other, back, then a smooth approach to upright. Local trajectory optimisers find
the family of the guess they start from; started from bang-bang sequences they find the
fast family, started from an energy pump a slower one (Tedrake, *Underactuated Robotics*,
trajectory optimisation; MuJoCo MPC's cart-pole task plans with iLQG and sampling on a
residual cost of the same terms). The cart-pole has one control, so iLQR's box
constraint is exact by clamping; its backward pass gives the feedback that tracks the
plan; it needs no solver beyond this module, and it compiles
(:mod:`smcsim.kernels.planning`), which a per-period replanner needs.

Near hanging at rest at the track's centre (within :data:`WARM_BAND`), where a swing-up
starts, iLQR starts instead from the planner's own plan from there and from that plan's
mirror image (the start's mirror is itself): a few tens of iterations, not the grid's
thousands of rollouts, and a plan at least as cheap on the starts the tests draw.

The plan is ``N`` forces held over control periods, on the frictionless cart-pole of the
controller's parameters stepped as MuJoCo's Euler integrator steps it (``nsub`` steps of
the physics step a period, joint damping implicit). Its cost is :class:`PlanCost`.

This module is the numpy reference, batched over runs (the batch axis first), of the
compiled planner, which :class:`SwingUpPlanner` runs by default; a test holds the two to
the same plans.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from smcsim import threads
from smcsim._validate import check_range, check_whole
from smcsim.control.lqr import solve_dare
from smcsim.kernels import planning as kp
from smcsim.plants.cartpole import CartPoleParams, wrap_angle

__all__ = [
    "REST",
    "WARM_BAND",
    "Plan",
    "PlanCost",
    "SwingUpPlanner",
    "reference_plan",
    "reference_warm",
]


@dataclass(frozen=True)
class PlanCost:
    """The plan's cost, per control period of ``dt`` s at state ``(x, theta, x', theta')``
    and force ``F``:

    ``dt [upright (1 - cos theta) + (cart x^2 + cart_rate x'^2 + pole_rate theta'^2 +
    effort (F / F_max)^2 + track max(|x| - room, 0)^2) / 2]``,

    ``room`` the half track less ``track_margin`` (m), plus at the horizon the cost to go
    of the infinite-horizon LQR of the same cost's quadratic model about upright at rest.
    The ``upright`` term dominates: a plan is cheaper the sooner the pole is up, so the
    plan is near the minimum-time swing-up, with effort and cart excursion as tie-breaks.
    Weights in SI units (per s, per m^2 s, ...)."""

    upright: float = 10.0
    cart: float = 0.5
    cart_rate: float = 0.05
    pole_rate: float = 0.01
    effort: float = 0.05
    track: float = 1e4
    track_margin: float = 0.15

    def __post_init__(self) -> None:
        for name in ("upright", "effort"):
            check_range(getattr(self, name), f"plan cost {name}", low=0.0, low_open=True)
        for name in ("cart", "cart_rate", "pole_rate", "track", "track_margin"):
            check_range(getattr(self, name), f"plan cost {name}", low=0.0)


# the bang-bang first guesses (s): the first push, the push back, the last push
FIRST_PUSH = np.arange(0.05, 0.56, 0.05)
PUSH_BACK = np.arange(0.1, 0.95, 0.06)
LAST_PUSH = np.arange(0.0, 0.55, 0.06)
# hanging at rest at the centre, and how far off it (m, rad, m/s, rad/s; twice the
# spread of the foreign models' perturbed hanging starts) a plan starts from the plan
# made there
REST = np.array([0.0, np.pi, 0.0, 0.0])
REST.setflags(write=False)
WARM_BAND = (0.1, 0.1, 0.1, 0.2)


class Plan(NamedTuple):
    """Plans of ``n`` runs over ``N`` periods: ``forces (n, N)`` (N), ``states (n, N + 1,
    4)`` (``theta`` unwrapped from the start), the tracking ``gains (n, N, 4)`` (``F =
    forces[k] + gains[k] (z - states[k])``), ``cost (n,)``, and ``up_time (n,)`` the time
    after which the plan keeps ``|theta| < 0.1 rad`` (s; NaN: not up at its end); for a
    replan, ``step (n,)`` the line search's step it accepted (``None`` for a plan)."""

    forces: np.ndarray
    states: np.ndarray
    gains: np.ndarray
    cost: np.ndarray
    up_time: np.ndarray
    step: np.ndarray | None = None


@dataclass(frozen=True)
class SwingUpPlanner:
    """Plans swing-ups on the cart-pole ``params`` (the controller's model): force limit
    ``force_limit`` (N), half track ``track_limit`` (m; ``None``: unlimited), control
    period and physics step (s), the slider's viscous damping (N s/m), over ``horizon``
    s, by :class:`PlanCost` ``cost``; iLQR runs from the ``keep`` cheapest bang-bang
    guesses, each for at most ``max_iter`` iterations or until an iteration gains less
    than ``tol`` of the cost. From within ``warm_band`` of :data:`REST` (``|x|``,
    ``|theta - pi|``, ``|x'|``, ``|theta'|``; ``None``: never) iLQR starts from the plan
    from :data:`REST` and from its mirror image instead, the cheaper kept."""

    params: CartPoleParams
    force_limit: float
    control_period: float
    physics_step: float
    track_limit: float | None = None
    slider_damping: float = 0.0
    horizon: float = 2.5
    cost: PlanCost = field(default_factory=PlanCost)
    keep: int = 3
    max_iter: int = 300
    tol: float = 1e-9
    warm_band: tuple[float, float, float, float] | None = WARM_BAND

    def __post_init__(self) -> None:
        check_range(self.force_limit, "force_limit", low=0.0, low_open=True)
        check_range(self.control_period, "control_period", low=0.0, low_open=True)
        check_range(self.physics_step, "physics_step", low=0.0, low_open=True)
        nsub = self.control_period / self.physics_step
        if abs(nsub - round(nsub)) > 1e-9 * nsub:
            raise ValueError(
                f"control_period ({self.control_period} s) must be a whole number of "
                f"physics steps ({self.physics_step} s)"
            )
        if self.track_limit is not None:
            check_range(self.track_limit, "track_limit", low=self.cost.track_margin, low_open=True)
        check_range(self.slider_damping, "slider_damping", low=0.0)
        check_range(self.horizon, "plan horizon", low=self.control_period, high=60.0)
        check_whole(self.keep, "plan keep", low=1, high=100)
        check_whole(self.max_iter, "plan max_iter", low=1, high=10_000)
        check_range(self.tol, "plan tol", low=0.0)
        if self.warm_band is not None:
            band = np.asarray(self.warm_band, dtype=np.float64)
            if band.shape != (4,):
                raise ValueError(
                    f"plan warm_band must be 4 values (x, theta, x', theta'), got {band.shape}"
                )
            check_range(band, "plan warm_band", low=0.0)
        for name in ("cart_mass", "pole_mass", "pole_inertia", "pole_com", "gravity"):
            if np.ndim(getattr(self.params, name)):
                raise ValueError(f"the planner's model needs a scalar {name}")

    @property
    def nsub(self) -> int:
        return round(self.control_period / self.physics_step)

    @property
    def periods(self) -> int:
        return round(self.horizon / self.control_period)

    def model_row(self) -> np.ndarray:
        """The model as :data:`smcsim.kernels.planning.PLAN_MODEL`."""
        p = self.params
        return np.array(
            [
                p.cart_mass,
                p.pole_mass,
                p.pole_inertia,
                p.pole_com,
                p.gravity,
                p.hinge_damping,
                self.slider_damping,
            ],
            dtype=np.float64,
        )

    def cost_row(self) -> np.ndarray:
        """The cost as :data:`smcsim.kernels.planning.PLAN_COST`."""
        c = self.cost
        room = math.inf if self.track_limit is None else self.track_limit - c.track_margin
        values = (c.upright, c.cart, c.cart_rate, c.pole_rate, c.effort, c.track)
        return np.array([*values, self.force_limit, room], dtype=np.float64)

    def terminal(self) -> np.ndarray:
        """The cost to go ``P (4, 4)`` at the horizon: the discrete LQR of the period map
        linearised about upright at rest, with the cost's quadratic model as weights."""
        a, b = jacobians(
            np.zeros((1, 1, 4)),
            np.zeros((1, 1)),
            self.model_row()[None],
            self.nsub,
            self.physics_step,
        )
        c, dt = self.cost, self.control_period
        q = dt * np.diag([c.cart, c.upright, c.cart_rate, c.pole_rate])
        r = np.array([[dt * c.effort / self.force_limit**2]])
        return solve_dare(a[0, 0], b[0, 0][:, None], q, r)

    def starts(self) -> np.ndarray:
        """The bang-bang first guesses ``(S, 4)``: ``(sign, k1, k2, k3)`` in periods (see
        :func:`smcsim.kernels.planning.bang_bang`), within the horizon."""
        dt, n = self.control_period, self.periods
        rows = []
        for sign in (1.0, -1.0):
            for first in FIRST_PUSH:
                for back in PUSH_BACK:
                    for last in LAST_PUSH:
                        k1 = round(first / dt)
                        k2 = k1 + round(back / dt)
                        k3 = k2 + round(last / dt)
                        rows.append((sign, min(k1, n), min(k2, n), min(k3, n)))
        return np.array(rows, dtype=np.float64)

    @functools.cached_property
    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The model row, the cost row, the cost to go and the first guesses, made once."""
        return self.model_row(), self.cost_row(), self.terminal(), self.starts()

    def _rows(self, state: np.ndarray) -> tuple[np.ndarray, ...]:
        """``state`` checked as ``(n, 4)``, and the model, cost and cost to go per run."""
        s0 = np.ascontiguousarray(np.atleast_2d(np.asarray(state, dtype=np.float64)))
        if s0.ndim != 2 or s0.shape[1] != 4:
            raise ValueError(f"state must be (n, 4) (x, theta, x', theta'), got {s0.shape}")
        if not np.all(np.isfinite(s0)):
            raise ValueError("state must be finite")
        n = s0.shape[0]
        q, c, terminal, _ = self._tables
        return (
            s0,
            np.repeat(q[None], n, axis=0),
            np.repeat(c[None], n, axis=0),
            np.repeat(terminal[None], n, axis=0),
        )

    def near_rest(self, state: np.ndarray) -> np.ndarray:
        """Which rows of ``state (n, 4)`` are within ``warm_band`` of :data:`REST`."""
        s = np.atleast_2d(np.asarray(state, dtype=np.float64))
        if self.warm_band is None:
            return np.zeros(s.shape[0], dtype=bool)
        off = np.abs(np.stack([s[:, 0], wrap_angle(s[:, 1] - np.pi), s[:, 2], s[:, 3]], 1))
        return np.all(off <= np.asarray(self.warm_band), axis=1)

    def plan(self, state: np.ndarray, compiled: bool = True) -> Plan:
        """Plans from each row of ``state (n, 4)`` (``(x, theta, x', theta')``), compiled
        (or by the numpy reference, :func:`reference_plan` and :func:`reference_warm`):
        from the grid of first guesses, or from the plan from :data:`REST` for the rows
        :meth:`near_rest`."""
        s0, q, c, terminal = self._rows(state)
        near = self.near_rest(s0)
        if near.all() or not near.any():
            return self._plan(s0, q, c, terminal, warm=near.any(), compiled=compiled)
        far, warm = (
            self._plan(s0[rows], q[rows], c[rows], terminal[rows], warm=w, compiled=compiled)
            for rows, w in ((~near, False), (near, True))
        )
        merged = []
        for a, b in zip(far[:-1], warm[:-1], strict=True):  # the fields but step (None)
            out = np.empty((s0.shape[0], *a.shape[1:]), dtype=a.dtype)
            out[~near], out[near] = a, b
            merged.append(out)
        return Plan(*merged)

    def rest_plan(self, compiled: bool = True) -> Plan:
        """The plan from :data:`REST` by the grid of first guesses, compiled or by the
        reference (each made once, when first asked for)."""
        return self._rest_compiled if compiled else self._rest_reference

    @functools.cached_property
    def _rest_compiled(self) -> Plan:
        return self._plan(*self._rows(REST), warm=False, compiled=True)

    @functools.cached_property
    def _rest_reference(self) -> Plan:
        return self._plan(*self._rows(REST), warm=False, compiled=False)

    def _plan(self, s0, q, c, terminal, *, warm: bool, compiled: bool) -> Plan:
        """Plans from every row of ``s0``, all from the grid or all warm-started; compiled,
        the runs in blocks on the threads :func:`smcsim.threads.available`."""
        n, horizon, nsub, h = s0.shape[0], self.periods, self.nsub, self.physics_step
        first = self.rest_plan(compiled).forces[0] if warm else None
        starts, keep, max_iter, tol = self._tables[3], self.keep, self.max_iter, self.tol
        if not compiled and warm:
            return reference_warm(s0, q, c, nsub, h, terminal, first, max_iter, tol)
        if not compiled:
            return reference_plan(s0, q, c, nsub, h, terminal, starts, keep, max_iter, tol, horizon)
        forces = np.zeros((n, horizon))
        states = np.zeros((n, horizon + 1, 4))
        gains = np.zeros((n, horizon, 4))
        cost = np.zeros(n)

        def work(a: int, b: int) -> None:
            rows = (s0[a:b], q[a:b], c[a:b], nsub, h, terminal[a:b])
            out = (forces[a:b], states[a:b], gains[a:b], cost[a:b])
            if warm:
                kp.warm_batch(*rows, first, max_iter, tol, *out)
            else:
                kp.plan_batch(*rows, starts, keep, max_iter, tol, *out)

        threads.run_blocks(work, threads.blocks(n))
        return Plan(forces, states, gains, cost, up_time(states, self.control_period))

    def replan(
        self,
        state: np.ndarray,
        forces: np.ndarray,
        iterations: int = 1,
        compiled: bool = True,
        first_step: np.ndarray | None = None,
    ) -> Plan:
        """The receding-horizon step from each row of ``state (n, 4)``: ``iterations`` of
        iLQR warm-started from ``forces (n, N)`` (the last plan, shifted to start now), its
        feedback the last backward pass's (a step at the force limit has none). The line
        search starts at ``first_step (n,)`` (in ``(0, 1]``; ``None``: 1), and halves it
        until the cost falls; the step it accepted is the plan's ``step``."""
        s0, q, c, terminal = self._rows(state)
        forces = np.array(forces, dtype=np.float64, order="C")
        if forces.shape != (s0.shape[0], self.periods):
            raise ValueError(
                f"forces must be (n, {self.periods}) for a {self.horizon:g} s horizon, "
                f"got {forces.shape}"
            )
        iterations = check_whole(iterations, "replan iterations", low=1, high=self.max_iter)
        n = s0.shape[0]
        if first_step is None:
            step = np.ones(n)
        else:
            step = np.array(np.broadcast_to(first_step, (n,)), dtype=np.float64)
            check_range(step, "first_step", low=0.0, low_open=True, high=1.0)
        if not compiled:
            us, states, cost, _, gains, step = ilqr(
                s0, forces, q, c, self.nsub, self.physics_step, terminal, iterations, 0.0, step
            )
            return Plan(us, states, gains, cost, up_time(states, self.control_period), step)
        horizon, nsub, h = forces.shape[1], self.nsub, self.physics_step
        states = np.zeros((n, horizon + 1, 4))
        gains = np.zeros((n, horizon, 4))
        cost = np.zeros(n)

        def work(a: int, b: int) -> None:
            rows = (s0[a:b], q[a:b], c[a:b], nsub, h, terminal[a:b], iterations)
            kp.replan_batch(*rows, forces[a:b], states[a:b], gains[a:b], cost[a:b], step[a:b])

        threads.run_blocks(work, threads.blocks(n))
        return Plan(forces, states, gains, cost, up_time(states, self.control_period), step)


def up_time(states: np.ndarray, period: float, band: float = 0.1) -> np.ndarray:
    """The time after which each plan keeps ``|theta| < band`` (s; NaN: not up at its
    end), as ``swingup_time_s`` measures a run."""
    outside = np.abs(wrap_angle(states[:, :, 1])) >= band
    count = outside.shape[1]
    last = np.where(outside.any(axis=1), count - 1 - outside[:, ::-1].argmax(axis=1), -1)
    return np.where(last + 1 < count, (last + 1) * period, np.nan)


# --- the numpy reference of smcsim.kernels.planning, batched over runs -------------------


def period_step(s: np.ndarray, u: np.ndarray, q: np.ndarray, nsub: int, h: float) -> np.ndarray:
    """States ``(n, 4)`` after one period of forces ``u (n,)`` on models ``q (n, 7)``."""
    x, theta, x_dot, theta_dot = (s[:, i].copy() for i in range(4))
    cart, pole, inertia, com, gravity, hinge_damping, slider_damping = q.T
    ml = pole * com
    a11 = cart + pole + h * slider_damping
    a22 = inertia + pole * com * com + h * hinge_damping
    for _ in range(nsub):
        sn, cs = np.sin(theta), np.cos(theta)
        f_slider = u - slider_damping * x_dot + ml * sn * theta_dot * theta_dot
        f_hinge = -hinge_damping * theta_dot + ml * gravity * sn
        a12 = ml * cs
        det = a11 * a22 - a12 * a12
        x_dot = x_dot + h * (a22 * f_slider - a12 * f_hinge) / det
        theta_dot = theta_dot + h * (a11 * f_hinge - a12 * f_slider) / det
        x = x + h * x_dot
        theta = theta + h * theta_dot
    return np.stack([x, theta, x_dot, theta_dot], axis=1)


def stage_cost(s: np.ndarray, u: np.ndarray, c: np.ndarray, dt: float) -> np.ndarray:
    """:func:`smcsim.kernels.planning.stage_cost` of states ``(n, 4)``, forces ``(n,)``."""
    x, theta, x_dot, theta_dot = s.T
    over = np.maximum(np.abs(x) - c[:, kp.C_ROOM], 0.0)
    effort = u / c[:, kp.C_FORCE]
    return dt * (
        c[:, kp.C_UP] * (1.0 - np.cos(theta))
        + 0.5
        * (
            c[:, kp.C_X] * x * x
            + c[:, kp.C_V] * x_dot * x_dot
            + c[:, kp.C_W] * theta_dot * theta_dot
            + c[:, kp.C_U] * effort * effort
            + c[:, kp.C_TRACK] * over * over
        )
    )


def _offset(s: np.ndarray) -> np.ndarray:
    return np.stack([s[:, 0], wrap_angle(s[:, 1]), s[:, 2], s[:, 3]], axis=1)


def terminal_cost(s: np.ndarray, terminal: np.ndarray) -> np.ndarray:
    e = _offset(s)
    return 0.5 * np.einsum("ni,ni->n", e, np.einsum("nij,nj->ni", terminal, e))


def rollout(s0, us, q, c, nsub, h, terminal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(forces clipped (n, N), states (n, N + 1, 4), cost (n,))`` from ``s0 (n, 4)``."""
    n, count = us.shape
    us = np.clip(us, -c[:, kp.C_FORCE, None], c[:, kp.C_FORCE, None])
    states = np.empty((n, count + 1, 4))
    s = s0.copy()
    cost = np.zeros(n)
    for k in range(count):
        states[:, k] = s
        cost += stage_cost(s, us[:, k], c, nsub * h)
        s = period_step(s, us[:, k], q, nsub, h)
    states[:, count] = s
    return us, states, cost + terminal_cost(s, terminal)


def jacobians(states, us, q, nsub, h) -> tuple[np.ndarray, np.ndarray]:
    """``(a (n, N, 4, 4), b (n, N, 4))``: :func:`smcsim.kernels.planning.period_jacobian`
    at every period of every run at once."""
    n, count = us.shape
    s = states[:, :count].reshape(n * count, 4)
    x, theta, x_dot, theta_dot = (s[:, i].copy() for i in range(4))
    u = us.reshape(-1)
    cart, pole, inertia, com, gravity, hinge_damping, slider_damping = np.repeat(q, count, 0).T
    ml = pole * com
    mlg = ml * gravity
    a11 = cart + pole + h * slider_damping
    a22 = inertia + pole * com * com + h * hinge_damping
    phi = np.zeros((n * count, 4, 5))
    phi[:, range(4), range(4)] = 1.0
    for _ in range(nsub):
        sn, cs = np.sin(theta), np.cos(theta)
        f_slider = u - slider_damping * x_dot + ml * sn * theta_dot * theta_dot
        f_hinge = -hinge_damping * theta_dot + mlg * sn
        a12 = ml * cs
        det = a11 * a22 - a12 * a12
        acc_x = (a22 * f_slider - a12 * f_hinge) / det
        acc_t = (a11 * f_hinge - a12 * f_slider) / det
        d_det = 2.0 * a12 * ml * sn
        ds_t, ds_v = ml * cs * theta_dot * theta_dot, -slider_damping
        ds_w = 2.0 * ml * sn * theta_dot
        dh_t, dh_w = mlg * cs, -hinge_damping
        da12 = -ml * sn
        nx_t = a22 * ds_t - da12 * f_hinge - a12 * dh_t
        nt_t = a11 * dh_t - da12 * f_slider - a12 * ds_t
        ax = np.stack(
            [(nx_t - acc_x * d_det) / det, a22 * ds_v / det, (a22 * ds_w - a12 * dh_w) / det], 1
        )
        at = np.stack(
            [(nt_t - acc_t * d_det) / det, -a12 * ds_v / det, (a11 * dh_w - a12 * ds_w) / det], 1
        )
        # in the compiled order: theta, x', theta', then the force's own column
        dv = ax[:, 0, None] * phi[:, 1] + ax[:, 1, None] * phi[:, 2] + ax[:, 2, None] * phi[:, 3]
        dw = at[:, 0, None] * phi[:, 1] + at[:, 1, None] * phi[:, 2] + at[:, 2, None] * phi[:, 3]
        dv[:, 4] += a22 / det
        dw[:, 4] += -a12 / det
        row_v = phi[:, 2] + h * dv
        row_w = phi[:, 3] + h * dw
        phi = np.stack([phi[:, 0] + h * row_v, phi[:, 1] + h * row_w, row_v, row_w], axis=1)
        x_dot = x_dot + h * acc_x
        theta_dot = theta_dot + h * acc_t
        x = x + h * x_dot
        theta = theta + h * theta_dot
    return phi[:, :, :4].reshape(n, count, 4, 4), phi[:, :, 4].reshape(n, count, 4)


def backward(states, us, a, b, c, dt, terminal, mu, clamp):
    """:func:`smcsim.kernels.planning.backward` for every run: ``(ok (n,), feedforward
    (n, N), gain (n, N, 4))``."""
    n, count = us.shape
    force = c[:, kp.C_FORCE]
    vx = np.einsum("nij,nj->ni", terminal, _offset(states[:, count]))
    vxx = terminal.copy()
    feedforward = np.zeros((n, count))
    gain = np.zeros((n, count, 4))
    ok = np.ones(n, dtype=bool)
    for k in range(count - 1, -1, -1):
        x, theta, x_dot, theta_dot = states[:, k].T
        u = us[:, k]
        over = np.abs(x) - c[:, kp.C_ROOM]
        lx = np.zeros((n, 4))
        lxx = np.zeros((n, 4, 4))
        lx[:, 0] = dt * c[:, kp.C_X] * x
        lxx[:, 0, 0] = dt * c[:, kp.C_X]
        outside = over > 0.0
        lx[:, 0] += np.where(outside, dt * c[:, kp.C_TRACK] * over * np.sign(x), 0.0)
        lxx[:, 0, 0] += np.where(outside, dt * c[:, kp.C_TRACK], 0.0)
        lx[:, 1] = dt * c[:, kp.C_UP] * np.sin(theta)
        lxx[:, 1, 1] = dt * c[:, kp.C_UP] * np.cos(0.5 * theta) ** 2
        lx[:, 2] = dt * c[:, kp.C_V] * x_dot
        lxx[:, 2, 2] = dt * c[:, kp.C_V]
        lx[:, 3] = dt * c[:, kp.C_W] * theta_dot
        lxx[:, 3, 3] = dt * c[:, kp.C_W]
        lu = dt * c[:, kp.C_U] * u / (force * force)
        luu = dt * c[:, kp.C_U] / (force * force)
        ak, bk = a[:, k], b[:, k]
        vb = np.einsum("nij,nj->ni", vxx, bk)
        qx = lx + np.einsum("nji,nj->ni", ak, vx)
        qu = lu + np.einsum("ni,ni->n", bk, vx)
        qxx = lxx + np.einsum("nki,nkl,nlj->nij", ak, vxx, ak)
        quu = luu + np.einsum("ni,ni->n", bk, vb) + mu
        qux = np.einsum("ni,nij->nj", vb, ak)
        ok &= quu > 0.0
        quu = np.where(ok, quu, 1.0)
        step = -qu / quu
        fb = -qux / quu[:, None]
        if clamp:
            high, low = u + step > force, u + step < -force
            step = np.where(high, force - u, np.where(low, -force - u, step))
            fb = np.where((high | low)[:, None], 0.0, fb)
        feedforward[:, k] = step
        gain[:, k] = fb
        vx = qx + fb * (quu * step)[:, None] + fb * qu[:, None] + qux * step[:, None]
        vxx = (
            qxx
            + quu[:, None, None] * np.einsum("ni,nj->nij", fb, fb)
            + np.einsum("ni,nj->nij", fb, qux)
            + np.einsum("ni,nj->nij", qux, fb)
        )
        vxx = 0.5 * (vxx + vxx.transpose(0, 2, 1))
    return ok, feedforward, gain


def forward(s0, us, states, feedforward, gain, alpha, q, c, nsub, h, terminal):
    """:func:`smcsim.kernels.planning.forward` for every run (``alpha (n,)``)."""
    n, count = us.shape
    force = c[:, kp.C_FORCE]
    out = np.empty_like(states)
    out_us = np.empty_like(us)
    s = s0.copy()
    cost = np.zeros(n)
    for k in range(count):
        out[:, k] = s
        d = s - states[:, k]
        g = gain[:, k]
        u = us[:, k] + alpha * feedforward[:, k]
        u = u + (g[:, 0] * d[:, 0] + g[:, 1] * d[:, 1])  # in the compiled order
        u = u + (g[:, 2] * d[:, 2] + g[:, 3] * d[:, 3])
        u = np.clip(u, -force, force)
        out_us[:, k] = u
        cost += stage_cost(s, u, c, nsub * h)
        s = period_step(s, u, q, nsub, h)
    out[:, count] = s
    return out_us, out, cost + terminal_cost(s, terminal)


def ilqr(s0, us, q, c, nsub, h, terminal, max_iter, tol, first_step=None):
    """:func:`smcsim.kernels.planning.ilqr` for every run, each with its own
    regularisation, line search (from ``first_step (n,)``, 1 where ``None``) and stop:
    ``(forces, states, cost, iterations, feedback of the last accepted step (n, N, 4),
    the last step accepted (n,))``."""
    n = us.shape[0]
    first = np.ones(n) if first_step is None else np.asarray(first_step, dtype=np.float64)
    accepted = first.copy()
    us, states, cost = rollout(s0, us, q, c, nsub, h, terminal)
    last_gain = np.zeros((*us.shape, 4))
    mu = np.full(n, kp.MU_START)
    going = np.ones(n, dtype=bool)
    iterations = np.zeros(n, dtype=np.int64)
    dt = nsub * h
    while going.any():
        iterations[going] += 1
        a, b = jacobians(states, us, q, nsub, h)
        ok, feedforward, gain = backward(states, us, a, b, c, dt, terminal, mu, True)
        retry = going & ~ok
        mu[retry] *= 10.0
        going &= ~(retry & (mu > kp.MU_MAX))
        search = going & ok
        alpha = first.copy()
        found = np.zeros(n, dtype=bool)
        trial_us, trial, trial_cost = us.copy(), states.copy(), cost.copy()
        for _ in range(kp.LINE_SEARCH_STEPS):
            todo = search & ~found
            if not todo.any():
                break
            t_us, t_states, t_cost = forward(
                s0, us, states, feedforward, gain, alpha, q, c, nsub, h, terminal
            )
            better = todo & (t_cost < cost)
            trial_us[better], trial[better], trial_cost[better] = (
                t_us[better],
                t_states[better],
                t_cost[better],
            )
            found |= better
            alpha = np.where(todo & ~better, 0.5 * alpha, alpha)
        failed = search & ~found
        mu[failed] *= 10.0
        going &= ~(failed & (mu > kp.MU_MAX))
        gained = (cost - trial_cost) / np.maximum(np.abs(cost), 1e-300)
        us = np.where(found[:, None], trial_us, us)
        last_gain = np.where(found[:, None, None], gain, last_gain)
        states = np.where(found[:, None, None], trial, states)
        cost = np.where(found, trial_cost, cost)
        accepted = np.where(found, alpha, accepted)
        mu = np.where(found, np.maximum(mu / 3.0, kp.MU_MIN), mu)
        going &= ~(found & (gained < tol))
        going &= iterations < max_iter
    return us, states, cost, iterations, last_gain, accepted


def bang_bang(starts: np.ndarray, force: np.ndarray, count: int) -> np.ndarray:
    """The forces ``(S, N)`` of first guesses ``(S, 4)`` at force limits ``(S,)``."""
    k = np.arange(count)[None, :]
    sign, k1, k2, k3 = (starts[:, i, None] for i in range(4))
    level = np.where(k < k1, 1.0, np.where(k < k2, -1.0, np.where(k < k3, 1.0, 0.0)))
    return sign * force[:, None] * level


def reference_plan(s0, q, c, nsub, h, terminal, starts, keep, max_iter, tol, count) -> Plan:
    """:func:`smcsim.kernels.planning.plan_batch` in numpy: each run's guesses rolled out
    together, iLQR from its ``keep`` cheapest, the cheapest plan and its tracking gain."""
    n, m = s0.shape[0], starts.shape[0]
    guesses = np.concatenate(
        [bang_bang(starts, np.full(m, c[i, kp.C_FORCE]), count) for i in range(n)]
    )
    rows = np.repeat(np.arange(n), m)
    _, _, costs = rollout(s0[rows], guesses, q[rows], c[rows], nsub, h, terminal[rows])
    order = np.argsort(costs.reshape(n, m), axis=1, kind="stable")[:, : min(keep, m)]
    picks = (np.arange(n)[:, None] * m + order).reshape(-1)
    runs = rows[picks]
    us, _, cost, _, _, _ = ilqr(
        s0[runs], guesses[picks], q[runs], c[runs], nsub, h, terminal[runs], max_iter, tol
    )
    best = np.argmin(cost.reshape(n, -1), axis=1)  # the first of equal costs, as compiled
    return tracking(s0, us[np.arange(n) * order.shape[1] + best], q, c, nsub, h, terminal)


def reference_warm(s0, q, c, nsub, h, terminal, warm, max_iter, tol) -> Plan:
    """:func:`smcsim.kernels.planning.warm_batch` in numpy: iLQR from ``warm (N,)`` and
    from ``-warm`` for each run, the cheaper plan and its tracking gain."""
    n = s0.shape[0]
    runs = np.repeat(np.arange(n), 2)
    guesses = np.tile(np.stack([warm, -warm]), (n, 1))
    us, _, cost, _, _, _ = ilqr(
        s0[runs], guesses, q[runs], c[runs], nsub, h, terminal[runs], max_iter, tol
    )
    best = np.argmin(cost.reshape(n, 2), axis=1)  # warm where equal, as compiled
    return tracking(s0, us[2 * np.arange(n) + best], q, c, nsub, h, terminal)


def tracking(s0, us, q, c, nsub, h, terminal) -> Plan:
    """:func:`smcsim.kernels.planning.tracking` for every run: the plans ``us (n, N)``
    with their states, cost, tracking gains and up time."""
    n = s0.shape[0]
    us, states, cost = rollout(s0, us, q, c, nsub, h, terminal)
    a, b = jacobians(states, us, q, nsub, h)
    mu = np.zeros(n)
    ok, _, gain = backward(states, us, a, b, c, nsub * h, terminal, mu, False)
    while not ok.all():
        mu = np.where(ok, mu, np.where(mu == 0.0, kp.MU_START, 10.0 * mu))
        retry, _, again = backward(states, us, a, b, c, nsub * h, terminal, mu, False)
        gain = np.where((~ok & retry)[:, None, None], again, gain)
        ok |= retry
        gain[mu > kp.MU_MAX] = 0.0
        ok |= mu > kp.MU_MAX
    return Plan(us, states, gain, cost, up_time(states, nsub * h))
