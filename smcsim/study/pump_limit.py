"""What the strongest energy pump can reach on a given plant: the reference a swing-up's
success over a mismatch envelope is read against.

A swing-up from hanging must raise the pendulum's energy ``E = J theta'^2 / 2 + m g l
(cos theta - 1)`` from ``-2 m g l`` to 0. Through the cart, ``E' = -m l cos theta theta'
x'' - b theta'^2``, and ``x''`` rises with the force ``F``, so at every instant the
largest pumping power comes from the full motor force against ``theta' cos theta``: ``F =
-F_max sign(theta' cos theta)``. :func:`full_force_pump` runs that pump on the *true*
plant, which it is given: it knows the true force limit, hinge damping and slider
friction and, unlike a controller, works without delay or sensor noise. It brakes at
full force once the cart, decelerating at ``brake_fraction (F_max - friction) / (M +
m)``, would stop past ``track_limit - track_margin``. A plant it cannot bring to within
``energy_tolerance m g l`` of upright energy before ``horizon``, without the cart reaching
the track's end, is one where an energy-pumping swing-up has no margin left: greedy
pumping is not proven optimal, so this is a reference, not a bound on every controller.

The plant is integrated as MuJoCo integrates the shipped model (semi-implicit Euler,
``physics_step``), the force held over each ``control_period``; slider friction is
Coulomb friction ``mu`` (``mu sign(x')`` in motion; at rest it holds the cart against up
to ``mu`` of what would move it).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from smcsim._validate import check_range
from smcsim.plants.cartpole import TRACK_MARGIN_M, CartPoleParams

__all__ = ["PumpReach", "full_force_pump"]


class PumpReach(NamedTuple):
    """Per plant, ``(n,)`` each: whether the pump brought the pole to upright energy in time
    with the cart on its track, when (s; NaN if never), the highest energy reached until
    then (a fraction of ``m g l``, 0 upright at rest, capped at 0) and the cart's largest
    excursion until then (m)."""

    reached: np.ndarray
    time_s: np.ndarray
    max_energy: np.ndarray
    max_abs_cart_m: np.ndarray


def full_force_pump(
    params: CartPoleParams,
    *,
    force_limit: float | np.ndarray,
    track_limit: float,
    slider_friction: float | np.ndarray = 0.0,
    horizon: float = 8.0,
    control_period: float = 0.01,
    physics_step: float = 0.001,
    track_margin: float = 0.15,
    brake_fraction: float = 0.8,
    energy_tolerance: float = 0.02,
) -> PumpReach:
    """Run the full-force energy pump from hanging at rest on each plant of ``params``
    (arrays ``(n,)`` or scalars, broadcast together), true motor force ``force_limit``
    (N) and slider Coulomb friction ``slider_friction`` (N), for ``horizon`` s on a
    track of half length ``track_limit`` (m); see the module's text for the rule and
    what it shows."""
    check_range(track_limit, "track_limit", low=0.0, low_open=True)
    check_range(horizon, "horizon", low=0.0, low_open=True)
    check_range(physics_step, "physics_step", low=0.0, low_open=True, high=control_period)
    check_range(track_margin, "track_margin", low=0.0, high=track_limit)
    check_range(brake_fraction, "brake_fraction", low=0.0, low_open=True, high=1.0)
    check_range(energy_tolerance, "energy_tolerance", low=0.0, high=2.0)
    check_range(force_limit, "force_limit", low=0.0, low_open=True)
    check_range(slider_friction, "slider_friction", low=0.0)
    sub = round(control_period / physics_step)
    if not np.isclose(sub * physics_step, control_period):
        raise ValueError(
            f"control_period must be a whole number of physics steps ({physics_step} s), "
            f"got {control_period}"
        )
    p = params
    columns = np.broadcast_arrays(
        *(
            np.atleast_1d(np.asarray(v, dtype=float))
            for v in (
                p.cart_mass,
                p.pole_mass,
                p.pole_com,
                p.hinge_inertia,
                p.gravity,
                p.hinge_damping,
                force_limit,
                slider_friction,
            )
        )
    )
    cart, m, com, inertia, gravity, damping, force, friction = columns
    n = cart.size
    total, ml, mgl = cart + m, m * com, m * gravity * com
    deceleration = brake_fraction * np.maximum(force - friction, 1e-9) / total
    room = track_limit - track_margin

    x, x_dot = np.zeros(n), np.zeros(n)
    theta, theta_dot = np.full(n, np.pi), np.zeros(n)
    time_s = np.full(n, np.nan)  # when upright energy was first reached on the track
    max_energy = np.full(n, -2.0)
    max_cart = np.zeros(n)
    hit = np.zeros(n, dtype=bool)  # the track's end reached before upright energy
    for k in range(round(horizon / control_period)):
        weight = theta_dot * np.cos(theta)
        u = -force * np.where(weight == 0, -1.0, np.sign(weight))  # from rest: push
        stop = x + x_dot * np.abs(x_dot) / (2 * deceleration)
        brake = (np.abs(stop) > room) & (x * x_dot > 0)
        u = np.where(brake, -np.sign(x_dot) * force, u)
        for _ in range(sub):
            s, c = np.sin(theta), np.cos(theta)
            den = total * inertia - (ml * c) ** 2
            torque = mgl * s - damping * theta_dot
            # at rest, static friction holds the cart against up to `friction` N of what
            # would move it: the motor and the pole's reaction
            hold = ml * c * torque / inertia - ml * theta_dot**2 * s
            applied = np.where(
                np.abs(x_dot) > 1e-9,
                u - friction * np.sign(x_dot),
                u + np.clip(hold - u, -friction, friction),
            )
            push = applied + ml * theta_dot**2 * s
            x_dot = x_dot + physics_step * (inertia * push - ml * c * torque) / den
            theta_dot = theta_dot + physics_step * (total * torque - ml * c * push) / den
            x = x + physics_step * x_dot
            theta = theta + physics_step * theta_dot
            pending = np.isnan(time_s)
            max_cart = np.where(pending, np.maximum(max_cart, np.abs(x)), max_cart)
            hit |= pending & (np.abs(x) >= track_limit - TRACK_MARGIN_M)
        energy = (0.5 * inertia * theta_dot**2 + mgl * (np.cos(theta) - 1.0)) / mgl
        pending = np.isnan(time_s)
        max_energy = np.where(pending, np.maximum(max_energy, energy), max_energy)
        time_s[pending & ~hit & (energy >= -energy_tolerance)] = (k + 1) * control_period
    return PumpReach(~np.isnan(time_s), time_s, np.minimum(max_energy, 0.0), max_cart)
