"""Which plants a swing-up can reach: the reference a swing-up's success over a mismatch
envelope is read against.

A swing-up from hanging must raise the pendulum's energy ``E = J theta'^2 / 2 + m g l
(cos theta - 1)`` from ``-2 m g l`` to 0. Through the cart, ``E' = -m l cos theta theta'
x'' - b theta'^2``, and ``x''`` rises with the force ``F``, so at every instant the
largest pumping power comes from the full motor force against ``theta' cos theta``. Three
strategies run on the *true* plant, which they are given (the true force limit, hinge
damping and slider friction; no delay, no sensor noise):

- :func:`full_force_pump`, the greedy pump ``F = -F_max sign(theta' cos theta)``, braking at
  full force once the cart, decelerating at ``brake_fraction (F_max - friction) / (M + m)``,
  would stop past ``track_limit - track_margin``;
- :func:`recentring_pump`, the pump with a cart spring, ``F = clip(-F_max sign(theta' cos
  theta) - (M + m) spring x, +-F_max)``, its braking planned to ``brake_room``: it gives up
  pumping power to keep the cart near the centre, so less is lost to braking;
- an open-loop optimisation of the force sequence on the true plant: bang-bang forces
  whose switching times (CMA-ES) start from those of the other strategies' runs closest
  to upright energy, each period's force the mean over the period (so ``|F| <= F_max``),
  searched on the analytic plant and confirmed on the plant's MuJoCo model (searched on
  there where an open-loop sequence falls short on the engine).

:func:`reachability` runs them in that order, each on the plants the ones before it did
not reach. A plant is reached when a strategy brings it within ``energy_tolerance m g l``
of upright energy before ``horizon`` with the cart short of the track's end. Each
strategy's success is demonstrated on the plant, so the count is a **lower bound on the
plants that are reachable**: a plant none of them reaches may still be reachable by
another force sequence, and a reached plant says nothing about what a controller with
delay, noise and a wrong model can do there.

The plant is integrated as MuJoCo integrates the shipped model (semi-implicit Euler,
``physics_step``), the force held over each ``control_period``; slider friction is
Coulomb friction ``mu`` (``mu sign(x')`` in motion; at rest it holds the cart against up
to ``mu`` of what would move it): ``tests/study/test_pump_limit.py`` holds the greedy
pump to MuJoCo's. The optimisation replays force sequences with
:func:`smcsim.kernels.replay_cartpole_forces`, the compiled twin of :func:`replay`, and
with ``mujoco.rollout`` on the engine.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from smcsim._validate import check_range, check_whole
from smcsim.plants.cartpole import TRACK_MARGIN_M, CartPoleParams

__all__ = [
    "STRATEGIES",
    "PumpReach",
    "Reachability",
    "full_force_pump",
    "reachability",
    "recentring_pump",
    "replay",
]

STRATEGIES = ("greedy", "recentring", "optimised")


class PumpReach(NamedTuple):
    """Per plant, ``(n,)`` each: whether the strategy brought the pole to upright energy in
    time with the cart on its track, when (s; NaN if never), the highest energy reached
    until then (a fraction of ``m g l``, 0 upright at rest, capped at 0), the cart's
    largest excursion until then (m); and the forces applied, ``(n, periods)`` (N)."""

    reached: np.ndarray
    time_s: np.ndarray
    max_energy: np.ndarray
    max_abs_cart_m: np.ndarray
    forces: np.ndarray


class _Plants(NamedTuple):
    """The true plants as columns ``(n,)``."""

    cart: np.ndarray
    pole: np.ndarray
    com: np.ndarray
    inertia: np.ndarray  # about the hinge
    gravity: np.ndarray
    damping: np.ndarray
    force: np.ndarray  # the motor's true force limit (N)
    friction: np.ndarray

    @property
    def rows(self) -> np.ndarray:
        """``(n, 8)`` rows in the order :func:`smcsim.kernels.replay_cartpole_forces`
        reads them."""
        return np.ascontiguousarray(np.stack(self, axis=1))


class _Horizon(NamedTuple):
    periods: int
    control_period: float
    substeps: int
    physics_step: float
    track_limit: float
    energy_tolerance: float


def _setup(
    params: CartPoleParams,
    force_limit: float | np.ndarray,
    slider_friction: float | np.ndarray,
    track_limit: float,
    horizon: float,
    control_period: float,
    physics_step: float,
    energy_tolerance: float,
) -> tuple[_Plants, _Horizon]:
    check_range(track_limit, "track_limit", low=0.0, low_open=True)
    check_range(horizon, "horizon", low=0.0, low_open=True)
    check_range(physics_step, "physics_step", low=0.0, low_open=True, high=control_period)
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
    cart, m, com, inertia, gravity, damping, force, friction = (c.copy() for c in columns)
    plants = _Plants(cart, m, com, inertia, gravity, damping, force, friction)
    steps = _Horizon(
        round(horizon / control_period),
        control_period,
        sub,
        physics_step,
        float(track_limit),
        float(energy_tolerance),
    )
    return plants, steps


# a strategy's force for each plant from (period, x, x', theta, theta')
Policy = Callable[[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def _simulate(plants: _Plants, steps: _Horizon, policy: Policy) -> PumpReach:
    """Every plant from hanging at rest under ``policy``, until the horizon (numpy, one
    batch)."""
    cart, m, com, inertia, gravity, damping, force, friction = plants
    n = cart.size
    total, ml, mgl = cart + m, m * com, m * gravity * com
    h = steps.physics_step
    x, x_dot = np.zeros(n), np.zeros(n)
    theta, theta_dot = np.full(n, np.pi), np.zeros(n)
    time_s = np.full(n, np.nan)  # when upright energy was first reached on the track
    max_energy = np.full(n, -2.0)
    max_cart = np.zeros(n)
    hit = np.zeros(n, dtype=bool)  # the track's end reached before upright energy
    forces = np.zeros((n, steps.periods))
    for k in range(steps.periods):
        u = np.clip(policy(k, x, x_dot, theta, theta_dot), -force, force)
        forces[:, k] = u
        for _ in range(steps.substeps):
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
            x_dot = x_dot + h * (inertia * push - ml * c * torque) / den
            theta_dot = theta_dot + h * (total * torque - ml * c * push) / den
            x = x + h * x_dot
            theta = theta + h * theta_dot
            pending = np.isnan(time_s)
            max_cart = np.where(pending, np.maximum(max_cart, np.abs(x)), max_cart)
            hit |= pending & (np.abs(x) >= steps.track_limit - TRACK_MARGIN_M)
        energy = (0.5 * inertia * theta_dot**2 + mgl * (np.cos(theta) - 1.0)) / mgl
        pending = np.isnan(time_s)
        max_energy = np.where(pending, np.maximum(max_energy, energy), max_energy)
        reached = pending & ~hit & (energy >= -steps.energy_tolerance)
        time_s[reached] = (k + 1) * steps.control_period
    return PumpReach(~np.isnan(time_s), time_s, np.minimum(max_energy, 0.0), max_cart, forces)


def _braking(plants: _Plants, brake_fraction: float, room: float):
    """Where full braking (``brake_fraction`` of what the motor has past friction) would
    stop the cart past ``room`` of the centre, heading out: ``(x, x') -> mask``."""
    deceleration = (
        brake_fraction
        * np.maximum(plants.force - plants.friction, 1e-9)
        / (plants.cart + plants.pole)
    )

    def heading_out(x: np.ndarray, x_dot: np.ndarray) -> np.ndarray:
        stop = x + x_dot * np.abs(x_dot) / (2 * deceleration)
        return (np.abs(stop) > room) & (x * x_dot > 0)

    return heading_out


def _pump(plants: _Plants, spring: float, room: float, brake_fraction: float) -> Policy:
    """The full-force pump with a cart spring (1/s^2) and braking planned to ``room`` (m)."""
    brake = _braking(plants, brake_fraction, room)
    force, total = plants.force, plants.cart + plants.pole

    def policy(k, x, x_dot, theta, theta_dot):
        weight = theta_dot * np.cos(theta)
        u = -force * np.where(weight == 0, -1.0, np.sign(weight))  # from rest: push
        u = np.clip(u - total * spring * x, -force, force)
        return np.where(brake(x, x_dot), -np.sign(x_dot) * force, u)

    return policy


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
    """The greedy full-force pump from hanging at rest on each plant of ``params`` (arrays
    ``(n,)`` or scalars, broadcast together), true motor force ``force_limit`` (N) and
    slider Coulomb friction ``slider_friction`` (N), for ``horizon`` s on a track of half
    length ``track_limit`` (m), braking to stop ``track_margin`` short of its end; see
    the module's text."""
    plants, steps = _setup(
        params,
        force_limit,
        slider_friction,
        track_limit,
        horizon,
        control_period,
        physics_step,
        energy_tolerance,
    )
    check_range(track_margin, "track_margin", low=0.0, high=track_limit)
    check_range(brake_fraction, "brake_fraction", low=0.0, low_open=True, high=1.0)
    return _simulate(plants, steps, _pump(plants, 0.0, track_limit - track_margin, brake_fraction))


def recentring_pump(
    params: CartPoleParams,
    *,
    force_limit: float | np.ndarray,
    track_limit: float,
    spring: float,
    brake_room: float,
    slider_friction: float | np.ndarray = 0.0,
    horizon: float = 8.0,
    control_period: float = 0.01,
    physics_step: float = 0.001,
    brake_fraction: float = 0.8,
    energy_tolerance: float = 0.02,
) -> PumpReach:
    """The pump with a cart spring ``spring`` (1/s^2, times ``M + m`` in the force), its
    braking planned to stop the cart within ``brake_room`` (m) of the centre; otherwise
    as :func:`full_force_pump`."""
    plants, steps = _setup(
        params,
        force_limit,
        slider_friction,
        track_limit,
        horizon,
        control_period,
        physics_step,
        energy_tolerance,
    )
    check_range(spring, "spring", low=0.0)
    check_range(brake_room, "brake_room", low=0.0, low_open=True, high=track_limit)
    check_range(brake_fraction, "brake_fraction", low=0.0, low_open=True, high=1.0)
    return _simulate(plants, steps, _pump(plants, spring, brake_room, brake_fraction))


def replay(
    params: CartPoleParams,
    forces: np.ndarray,
    *,
    force_limit: float | np.ndarray,
    track_limit: float,
    slider_friction: float | np.ndarray = 0.0,
    control_period: float = 0.01,
    physics_step: float = 0.001,
    energy_tolerance: float = 0.02,
) -> PumpReach:
    """The open-loop force sequences ``forces`` ``(n, periods)`` (N, clipped to each
    plant's ``force_limit``) on each plant, from hanging at rest (the numpy reference of
    :func:`smcsim.kernels.replay_cartpole_forces`)."""
    forces = np.atleast_2d(np.asarray(forces, dtype=float))
    plants, steps = _setup(
        params,
        force_limit,
        slider_friction,
        track_limit,
        forces.shape[1] * control_period,
        control_period,
        physics_step,
        energy_tolerance,
    )
    if forces.shape[0] != plants.cart.size or not np.all(np.isfinite(forces)):
        raise ValueError(
            f"forces must be finite, one row per plant ({plants.cart.size}), got shape "
            f"{forces.shape}"
        )
    return _simulate(plants, steps, lambda k, *_: forces[:, k])


def _switching_forces(times: np.ndarray, first: float, force: float, steps: _Horizon):
    """Bang-bang forces ``first * force`` flipping sign at ``times`` (s), each period's
    the mean over the period: ``(periods,)``."""
    times = np.sort(np.clip(times, 0.0, steps.periods * steps.control_period))
    edges = np.arange(steps.periods + 1) * steps.control_period
    # G(t) = int_0^t (-1)^(switches before tau) dtau, piecewise linear through the switches
    signs = (-1.0) ** np.arange(times.size + 1)
    at_switch = np.concatenate(
        [[0.0], np.cumsum(signs[:-1] * np.diff(np.concatenate([[0.0], times])))]
    )
    before = np.searchsorted(times, edges, side="right")
    start = np.concatenate([[0.0], times])[before]
    g = at_switch[before] + signs[before] * (edges - start)
    # the mean of +-force over a period, clipped to +-force against rounding
    return np.clip(first * force * np.diff(g) / steps.control_period, -force, force)


def _switches(forces: np.ndarray, period: float) -> tuple[np.ndarray, float]:
    """The switching times (s, at period starts) and first sign of a recorded sequence."""
    sign = np.where(forces >= 0, 1.0, -1.0)
    flips = np.flatnonzero(np.diff(sign) != 0) + 1
    return flips * period, float(sign[0])


# evaluates force sequences (n, periods) on one plant: (time_s, max_energy, hit)
Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _twin(plants: _Plants, steps: _Horizon) -> Evaluate:
    """Force sequences on the analytic plant of one row (compiled)."""
    from smcsim import kernels

    row = plants.rows

    def evaluate(forces: np.ndarray):
        time_s, max_energy, _, hit = kernels.replay_cartpole_forces(
            forces,
            np.repeat(row, len(forces), axis=0),
            steps.control_period,
            steps.substeps,
            steps.physics_step,
            steps.track_limit - TRACK_MARGIN_M,
            steps.energy_tolerance,
        )
        return time_s, max_energy, hit

    return evaluate


def _engine(plants: _Plants, steps: _Horizon) -> Evaluate:
    """Force sequences on the MuJoCo model of one row (``mujoco.rollout``): the motor's
    force limit, the hinge damping and the slider's frictionloss of the plant."""
    import mujoco
    from mujoco import rollout

    from smcsim.plants.mjcf import build_spec

    p = _Plants(*(float(c[0]) for c in plants))
    params = CartPoleParams(
        cart_mass=p.cart,
        pole_mass=p.pole,
        pole_inertia=p.inertia - p.pole * p.com**2,
        pole_com=p.com,
        gravity=p.gravity,
        hinge_damping=p.damping,
    )
    spec = build_spec(
        track_limit=steps.track_limit,
        force_limit=p.force,
        physics_step=steps.physics_step,
        params=params,
    )
    spec.joint("slider").frictionloss = p.friction
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[1] = np.pi
    mujoco.mj_forward(model, data)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.empty(mujoco.mj_stateSize(model, kind))
    mujoco.mj_getState(model, data, start, kind)
    threads = [mujoco.MjData(model) for _ in range(2)]
    mgl = p.pole * p.gravity * p.com
    sub, end = steps.substeps, steps.track_limit - TRACK_MARGIN_M

    def evaluate(forces: np.ndarray):
        control = np.repeat(forces[:, :, None], sub, axis=1)
        states, _ = rollout.rollout(model, threads, np.tile(start, (len(forces), 1)), control)
        x = np.abs(states[:, :, 1])  # state: time, qpos (x, theta), qvel (x', theta')
        theta, rate = states[:, sub - 1 :: sub, 2], states[:, sub - 1 :: sub, 4]
        energy = (0.5 * p.inertia * rate**2 + mgl * (np.cos(theta) - 1.0)) / mgl
        periods = energy.shape[1]
        up = energy >= -steps.energy_tolerance
        first_up = np.where(up.any(axis=1), up.argmax(axis=1), periods)
        out = x >= end
        first_out = np.where(out.any(axis=1), out.argmax(axis=1) // sub, periods)
        reached = first_up < np.minimum(first_out, periods)
        time_s = np.where(reached, (first_up + 1) * steps.control_period, np.nan)
        until = np.minimum(np.minimum(first_up, first_out) + 1, periods)
        max_energy = np.array([e[:u].max() for e, u in zip(energy, until, strict=True)])
        return time_s, max_energy, first_out < periods

    return evaluate


def _search(
    start: np.ndarray,
    first: float,
    force: float,
    steps: _Horizon,
    evaluate: Evaluate,
    generations: int,
    seed: int,
    refine: int = 0,
    population: int = 32,
    sigma: float = 0.03,
) -> tuple[float, np.ndarray] | None:
    """CMA-ES over the switching times (s) of bang-bang forces from ``start``: once a
    sequence reaches upright energy on the track, ``refine`` generations more for an
    earlier one; the earliest ``(time_s, forces)``, or ``None``. The cost ranks every
    sequence that reaches below every one that does not: the time it reaches, else
    ``horizon`` plus ten times the energy it lacks, plus 2 if the cart hits the track's
    end."""
    import cma

    horizon = steps.periods * steps.control_period
    options = {"popsize": population, "seed": seed, "verbose": -9, "bounds": [0.0, horizon]}
    es = cma.CMAEvolutionStrategy(start, sigma, options)
    best: tuple[float, np.ndarray] | None = None
    left = generations
    while left > 0:
        left -= 1
        candidates = np.array(es.ask())
        forces = np.stack([_switching_forces(z, first, force, steps) for z in candidates])
        time_s, max_energy, hit = evaluate(forces)
        done = ~np.isnan(time_s)
        if done.any():
            j = int(np.argmin(np.where(done, time_s, np.inf)))
            if best is None:
                left = refine
            if best is None or time_s[j] < best[0]:
                best = float(time_s[j]), forces[j]
        cost = np.where(done, time_s, horizon + 10.0 * np.minimum(-max_energy, 2.0) + 2.0 * hit)
        es.tell(list(candidates), list(cost))
    return best


def _optimise(
    plants: _Plants,
    steps: _Horizon,
    seeds: Sequence[np.ndarray],
    generations: int,
    engine_generations: int,
    seed: int = 0,
) -> tuple[float, np.ndarray] | None:
    """For one plant (``plants`` of one row): from each recorded force sequence of
    ``seeds``, the switching times searched on the analytic plant; the sequences found
    replayed on the MuJoCo model of the plant, the earliest that reaches there returned;
    where none does (an open-loop sequence meets the small differences between the two
    plants unchecked), the search goes on from each on the engine, for up to
    ``engine_generations``. The engine's ``(time_s, forces)``, or ``None``."""
    force = float(plants.force[0])
    twin = _twin(plants, steps)
    found = []
    for k, recorded in enumerate(seeds):
        start, first = _switches(np.asarray(recorded), steps.control_period)
        if start.size:
            # an earlier time on the analytic plant leaves the engine a margin
            hit = _search(start, first, force, steps, twin, generations, seed + 1 + k, refine=40)
            if hit is not None:
                found.append(hit[1])
    if not found:
        return None
    engine = _engine(plants, steps)
    time_s, _, _ = engine(np.stack(found))
    if not np.all(np.isnan(time_s)):
        best = int(np.nanargmin(time_s))
        return float(time_s[best]), found[best]
    for k, forces in enumerate(found):
        start, first = _switches(forces, steps.control_period)
        polished = _search(start, first, force, steps, engine, engine_generations, seed + 1 + k)
        if polished is not None:
            return polished
    return None


class Reachability(NamedTuple):
    """Per plant, ``(n,)`` each: whether one of :data:`STRATEGIES` reached upright energy
    in time on the track, which (``""`` for none), when (s, NaN for none), and its forces
    ``(n, periods)`` (N; 0 for none)."""

    reached: np.ndarray
    strategy: np.ndarray
    time_s: np.ndarray
    forces: np.ndarray


def reachability(
    params: CartPoleParams,
    *,
    force_limit: float | np.ndarray,
    track_limit: float,
    slider_friction: float | np.ndarray = 0.0,
    horizon: float = 8.0,
    control_period: float = 0.01,
    physics_step: float = 0.001,
    energy_tolerance: float = 0.02,
    springs: Sequence[float] = (1.0, 2.0, 4.0),
    brake_rooms: Sequence[float] = (1.2, 1.0),
    optimise: bool = True,
    generations: int = 150,
    engine_generations: int = 30,
    on_plant: Callable[[int, int], None] | None = None,
) -> Reachability:
    """The plants of ``params`` that :data:`STRATEGIES` reach, each tried on the plants the
    ones before it did not: the greedy pump, the recentring pump over ``springs`` x
    ``brake_rooms``, then (``optimise``) the open-loop optimisation seeded by the three
    runs of the plant that came closest to upright energy (``generations`` on the analytic
    plant, ``engine_generations`` on MuJoCo per seed). A lower bound on the reachable
    plants (see the module's text). ``on_plant(done, total)`` reports the optimisation's
    progress, one call per plant."""
    check_whole(generations, "generations", low=1)
    check_whole(engine_generations, "engine_generations", low=1)
    common = {
        "force_limit": force_limit,
        "track_limit": track_limit,
        "slider_friction": slider_friction,
        "horizon": horizon,
        "control_period": control_period,
        "physics_step": physics_step,
        "energy_tolerance": energy_tolerance,
    }
    greedy = full_force_pump(params, **common)
    reached = greedy.reached.copy()
    strategy = np.where(reached, "greedy", "").astype(object)
    time_s = greedy.time_s.copy()
    forces = np.where(reached[:, None], greedy.forces, 0.0)
    tried = [greedy]
    for spring in springs:
        for room in brake_rooms:
            run = recentring_pump(params, spring=spring, brake_room=room, **common)
            tried.append(run)
            new = ~reached & run.reached
            reached |= new
            strategy[new] = "recentring"
            time_s[new] = run.time_s[new]
            forces[new] = run.forces[new]
    if optimise:
        plants, steps = _setup(
            params,
            force_limit,
            slider_friction,
            track_limit,
            horizon,
            control_period,
            physics_step,
            energy_tolerance,
        )
        left = np.flatnonzero(~reached)
        for done, i in enumerate(left):
            closest = sorted(tried, key=lambda run: -run.max_energy[i])[:3]
            one = _Plants(*(np.array([c[i]]) for c in plants))
            found = _optimise(
                one, steps, [run.forces[i] for run in closest], generations, engine_generations
            )
            if found is not None:
                reached[i], strategy[i] = True, "optimised"
                time_s[i], forces[i] = found
            if on_plant is not None:
                on_plant(done + 1, left.size)
    return Reachability(reached, strategy, time_s, forces)
