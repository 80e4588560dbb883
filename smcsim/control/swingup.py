"""Swing-up from hanging: energy pumping, capture, balance, and the cart kept on its track.

The paper's law cannot swing the pole up by itself: ``g(theta)`` vanishes at
``theta = +-pi/2`` and the law leaves the cart free (``docs/paper.md``, point 7). This hybrid
controller has three modes, part of the trace:

``swing-up`` (0)
    Åström–Furuta energy pumping. With ``J = I + m l^2`` and ``E = J theta'^2 / 2 +
    m g l (cos theta - 1)`` (0 upright at rest, ``-2 m g l`` hanging), a cart acceleration
    ``a`` gives ``E' = -m l a theta' cos theta``; the command
    ``a = sat(k_E (E - E_m) sign(theta' cos theta), a_max) - k_x x - k_v x'`` drives ``E`` to
    a small margin ``E_m`` above upright while a spring-damper term recentres the cart, and a
    braking override keeps the stopping distance inside the track. ``a`` becomes a force by
    the model's inverse dynamics. ``E`` comes from an energy observer that needs no model
    parameter (see :meth:`SwingUpController._energy`), and the sign of ``theta'`` flips only
    once ``|theta'|`` leaves a dead band, so that sensor noise cannot stall the pump at rest.
``capture`` (1)
    Entered once ``|theta| < capture_angle``. By default a full-state LQR on the nominal
    model linearised about upright catches the pole and the cart together (``capture_lqr``;
    otherwise the balance law does it alone). A capture whose cart could not stop short of
    the track's end under full braking is given up: the cart brakes, the pole falls, the
    pump starts again. Back to swing-up if ``|theta| > release_angle``.
``balance`` (2)
    Once ``|theta - theta_ref| < balance_angle`` and ``|theta'| < balance_rate``: the balance
    law (PID-SMC by default) tracks a lean ``theta_ref = -sat(k_lx x + k_lv x' + k_li int x,
    lean_max)``, an outer loop that brings the cart back to the centre (quasi-static ``x'' ~
    g theta``, so ``x'' + g k_lv x' + g k_lx x = 0``; the integral overcomes the slider's
    static friction), and leans up to ``brake_lean`` towards the centre while the cart would
    overrun its track. This outer loop is our extension of the paper's law, which regulates
    ``theta`` only.

Angles are wrapped to ``(-pi, pi]`` for control. Forces are clipped to the actuator limit.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from smcsim._validate import check_range, check_whole
from smcsim.control.controllers import (
    ControllerState,
    ControlOutput,
    PIDController,
    SlidingModeController,
)
from smcsim.control.lqr import CartPoleLQR
from smcsim.control.planning import SwingUpPlanner
from smcsim.plants.cartpole import CartPoleParams, wrap_angle

__all__ = [
    "MODES",
    "PLAIN_SWINGUP",
    "SWINGUP_K",
    "SWINGUP_MODES",
    "SwingUpController",
    "SwingUpGains",
    "SwingUpState",
]

# the balance law's reaching gain k after capture: the paper's k = 35 turns the saturated
# law into a growing relay oscillation under a 10 N limit (see the tests)
SWINGUP_K = 5.0

MODES = ("swing-up", "capture", "balance")
# how the swing-up mode swings the pole up: the energy pump, or tracking a plan
SWINGUP_MODES = ("energy", "plan", "mpc")
# the planner's settings, and the swing-up modes that read them
PLANNER_SETTINGS = {
    "plan_horizon": ("plan", "mpc"),
    "plan_departure": ("plan", "mpc"),
    "replan_every": ("mpc",),
    "replan_iterations": ("mpc",),
}
# the fields of SwingUpState that hold the plans
PLAN_FIELDS = ("plan_step", "plan_forces", "plan_states", "plan_gains", "plan_up", "plan_alpha")
# SwingUpState.plan_step of a run without a plan yet, and of one that left its plan (it
# pumps until capture)
NO_PLAN, PUMPING = -1, -2
SWING, CAPTURE, BALANCE = 0, 1, 2


@dataclass(frozen=True)
class GainRange:
    """What a swing-up gain means and the values it may take: ``[low, high]`` (``low``
    excluded with ``low_open``; ``high`` ``None``: unbounded)."""

    doc: str
    low: float
    high: float | None = None
    low_open: bool = False


# the swing-up's per-run gains, described once: SwingUpGains checks them, and the
# scenarios' ``swing_*`` parameters are made from them
GAIN_RANGES: dict[str, GainRange] = {
    "energy_gain": GainRange("swing-up energy gain k_E ((m/s^2)/J)", 0.0),
    "accel_fraction": GainRange(
        "swing-up acceleration limit, a fraction of force_limit / (M + m)", 0.01, 1.0
    ),
    "cart_kx": GainRange("swing-up cart recentring spring (1/s^2)", 0.0),
    "cart_kv": GainRange("swing-up cart recentring damper (1/s)", 0.0),
    "track_margin": GainRange("track kept free at each end during the swing-up (m)", 0.0),
    "energy_margin": GainRange(
        "swing-up energy target above upright, a fraction of m g l", -0.5, 0.5
    ),
    "rate_deadband": GainRange(
        "swing-up: dead band of theta' before its sign flips (rad/s)", 0.0, 10.0
    ),
    "capture_brake": GainRange(
        "give up a capture whose cart would stop this close to an end under full braking "
        "(m; 0: never)",
        0.0,
    ),
    "lean_kx": GainRange("balance outer loop: lean per cart offset (rad/m)", 0.0),
    "lean_kv": GainRange("balance outer loop: lean per cart velocity (rad/(m/s))", 0.0),
    "lean_ki": GainRange("balance outer loop: lean per integral of cart offset (rad/(m s))", 0.0),
    "lean_max": GainRange("balance outer loop: lean limit (rad)", 0.0, 0.5),
    "lean_zone": GainRange(
        "balance outer loop: integrate the cart offset only this close to the centre (m)", 0.0
    ),
    "brake_lean": GainRange(
        "balance outer loop: lean limit while the cart would overrun (rad)", 0.0, 0.5
    ),
    "capture_lean": GainRange(
        "fraction of the lean loop (no integral) active in capture", 0.0, 1.0
    ),
}


@dataclass(frozen=True)
class SwingUpGains:
    """Gains of the swing-up and the mode logic (SI units). The defaults were chosen by
    searches over the mismatch envelope of ``benchmarks/robust_swingup.py`` (seeds 0 - 4) and
    the swing-up times of the nominal model and a foreign 1 m pole; :data:`PLAIN_SWINGUP`
    holds the earlier, model-energy swing-up for comparison."""

    energy_gain: float = 500.0  # k_E, (m/s^2) per J
    accel_fraction: float = 0.89  # a_max as a fraction of force_limit / (M + m)
    cart_kx: float = 5.6  # 1/s^2, recentring spring during swing-up
    cart_kv: float = 2.0  # 1/s, recentring damper during swing-up
    capture_angle: float = 0.26  # rad
    release_angle: float = 0.9  # rad
    balance_angle: float = 0.05  # rad
    balance_rate: float = 0.5  # rad/s
    lean_kx: float = 0.3  # rad/m
    lean_kv: float = 0.25  # rad/(m/s)
    lean_ki: float = 0.2  # rad/(m s), integral of the cart offset (overcomes static friction)
    lean_max: float = 0.09  # rad, below the swing-up criterion's 0.1 rad
    lean_zone: float = 0.2  # m: the cart offset is integrated only this close to the centre
    track_margin: float = 0.32  # m kept free at each end of the track during the swing-up
    energy_margin: float = 0.095  # pumping target above upright, a fraction of m g l
    energy_observer: bool = True  # pump on the parameter-free energy observer, not the model
    rate_deadband: float = 0.05  # rad/s: theta' must leave this band to flip its sign
    capture_lean: float = 1.0  # fraction of the lean loop (no integral) in capture
    brake_lean: float = 0.3  # rad: lean limit while the cart would overrun its track
    capture_brake: float = 0.15  # m: give up a capture that would stop closer to the end (0: never)
    capture_lqr: bool = True  # capture with a full-state LQR on the nominal model
    lqr_weights: tuple[float, float, float, float] = (3.0, 300.0, 10.0, 3.0)  # x, th, x', th'
    lqr_effort: float = 0.1  # weight of F^2 against the state weights (SI units)

    def __post_init__(self) -> None:
        for name, gain in GAIN_RANGES.items():
            check_range(
                getattr(self, name), name, low=gain.low, high=gain.high, low_open=gain.low_open
            )
        check_range(self.capture_angle, "capture_angle", low=0.0, low_open=True, high=np.pi / 2)
        if not np.all((self.capture_angle < self.release_angle) & (self.release_angle <= np.pi)):
            raise ValueError(
                f"release_angle must lie in (capture_angle, pi] = ({self.capture_angle}, pi], "
                f"got {self.release_angle}"
            )
        check_range(
            self.balance_angle, "balance_angle", low=0.0, low_open=True, high=self.capture_angle
        )
        check_range(self.balance_rate, "balance_rate", low=0.0, low_open=True)
        if len(self.lqr_weights) != 4:
            raise ValueError(
                f"lqr_weights must be 4 weights (x, theta, x', theta'), got {self.lqr_weights}"
            )
        for w in self.lqr_weights:
            check_range(w, "lqr_weights", low=0.0)
        check_range(self.lqr_effort, "lqr_effort", low=0.0, low_open=True)


# the swing-up before the envelope study: the model's energy, the balance law capturing
# alone, a slow lean loop (``benchmarks/robust_swingup.py``'s "before")
PLAIN_SWINGUP = {
    "energy_gain": 50.0,
    "accel_fraction": 0.9,
    "cart_kx": 6.0,
    "cart_kv": 3.0,
    "capture_angle": 0.35,
    "lean_kx": 0.1,
    "lean_kv": 0.2,
    "lean_ki": 0.0,
    "lean_max": 0.15,
    "lean_zone": 1e3,
    "track_margin": 0.25,
    "energy_margin": 0.0,
    "energy_observer": False,
    "rate_deadband": 0.0,
    "capture_lean": 0.0,
    "brake_lean": 0.0,
    "capture_brake": 0.0,
    "capture_lqr": False,
}


class SwingUpState(NamedTuple):
    integral: np.ndarray  # the balance law's integral of the angle error
    mode: np.ndarray  # int8 per run
    energy: np.ndarray  # the observer's normalised energy E / (m g l) (nan: not yet read)
    rate_sign: np.ndarray  # sign of theta', held while |theta'| is inside the dead band
    loss: np.ndarray  # learned loss rate b / (m g l), per (rad/s)^2 s
    swept: np.ndarray  # integral of theta'^2 since the last apex (rad^2/s)
    cart_integral: np.ndarray  # integral of x in balance mode (m s)
    cart_rate: np.ndarray  # measured x' at the previous period (m/s)
    weight: np.ndarray  # theta' cos theta at the previous period (rad/s)
    twist: np.ndarray  # the balance law's super-twisting state v (0 for the others)
    # swingup_mode plan: each run's plan (forces (n, N), states (n, N + 1, 4), tracking
    # gains (n, N, 4); N = 0 for the energy pump), the plan's period this period tracks
    # (-1: no plan yet), the period from which the plan holds the pole up, and the line
    # search's step the last replan accepted (mpc: the next one starts at twice it)
    plan_step: np.ndarray | None = None
    plan_forces: np.ndarray | None = None
    plan_states: np.ndarray | None = None
    plan_gains: np.ndarray | None = None
    plan_up: np.ndarray | None = None
    plan_alpha: np.ndarray | None = None


@dataclass(frozen=True)
class SwingUpController:
    """Hybrid swing-up and balance controller for the cart-pole; output is the cart force (N).

    ``params`` is the controller's model, ``balance`` any balance law on ``theta`` (leaning
    its reference to centre the cart) or a full-state law (the LQR, which centres it),
    ``slider_damping`` (N s/m) is compensated in the force. ``track_limit`` (m) of ``None``
    means an unlimited track (the braking override is then off).
    """

    params: CartPoleParams
    balance: SlidingModeController | PIDController | CartPoleLQR
    force_limit: float
    track_limit: float | None = None
    slider_damping: float = 0.0
    gains: SwingUpGains = SwingUpGains()
    swingup_mode: str = "energy"
    physics_step: float | None = None
    plan_horizon: float = 2.5
    replan_every: int = 1
    replan_iterations: int = 1
    plan_departure: float = 0.3

    needs_plant_state = True
    mode_names = MODES

    def __post_init__(self) -> None:
        check_range(self.force_limit, "force_limit", low=0.0, low_open=True)
        if self.track_limit is not None:
            check_range(self.track_limit, "track_limit", low=0.0, low_open=True)
        check_range(self.slider_damping, "slider_damping", low=0.0)
        if self.swingup_mode not in SWINGUP_MODES:
            raise ValueError(
                f"swingup_mode must be one of {', '.join(SWINGUP_MODES)}, got {self.swingup_mode!r}"
            )
        for name, modes in PLANNER_SETTINGS.items():  # none accepted and then ignored
            default = type(self).__dataclass_fields__[name].default
            if self.swingup_mode not in modes and getattr(self, name) != default:
                raise ValueError(
                    f"{name} is read only with swingup_mode {' or '.join(modes)}, not "
                    f"{self.swingup_mode}; set swingup_mode too, or leave {name} out"
                )
        if self.swingup_mode != "energy":
            if self.physics_step is None:
                raise ValueError(
                    f"swingup_mode {self.swingup_mode} needs the physics_step the model steps at"
                )
            check_range(
                self.plan_departure, "plan_departure", low=0.0, low_open=True, allow_inf=True
            )
            for name in ("replan_every", "replan_iterations"):
                check_whole(getattr(self, name), name, low=1, high=1000)
            self.planner  # noqa: B018 - checks the planner's settings now, not at the first step

    @functools.cached_property
    def planner(self) -> SwingUpPlanner | None:
        """The planner of ``swingup_mode`` ``plan`` and ``mpc`` on the controller's model
        (``None`` for the energy pump)."""
        if self.swingup_mode == "energy":
            return None
        return SwingUpPlanner(
            self.params,
            float(self.force_limit),
            self.control_period,
            float(self.physics_step),
            track_limit=None if self.track_limit is None else float(self.track_limit),
            slider_damping=float(self.slider_damping),
            horizon=float(self.plan_horizon),
        )

    @property
    def boundary_layer(self):
        return self.balance.boundary_layer

    @property
    def control_period(self) -> float:
        return self.balance.control_period

    def init(self, n: int) -> SwingUpState:
        count = 0 if self.planner is None else self.planner.periods
        return SwingUpState(
            integral=np.zeros(n),
            mode=np.zeros(n, dtype=np.int8),
            energy=np.full(n, np.nan),
            rate_sign=np.zeros(n),
            loss=np.zeros(n),
            swept=np.zeros(n),
            cart_integral=np.zeros(n),
            cart_rate=np.zeros(n),
            weight=np.zeros(n),
            twist=np.zeros(n),
            plan_step=np.full(n, NO_PLAN, dtype=np.int64),
            plan_forces=np.zeros((n, count)),
            plan_states=np.zeros((n, count + 1, 4)),
            plan_gains=np.zeros((n, count, 4)),
            plan_up=np.zeros(n, dtype=np.int64),
            plan_alpha=np.ones(n),
        )

    def energy(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        """Pendulum energy about the hinge relative to upright at rest (J)."""
        p = self.params
        return 0.5 * p.hinge_inertia * theta_dot**2 + p.pole_mass * p.gravity * p.pole_com * (
            np.cos(theta) - 1.0
        )

    def force_for_acceleration(
        self, accel: np.ndarray, theta: np.ndarray, theta_dot: np.ndarray
    ) -> np.ndarray:
        """Cart force (N, before damping compensation) giving ``x'' = accel`` in the model."""
        p = self.params
        s, c = np.sin(theta), np.cos(theta)
        mlc = p.pole_mass * p.pole_com * c
        den = (p.cart_mass + p.pole_mass) * p.hinge_inertia - mlc**2
        gravity_torque = p.pole_mass * p.gravity * p.pole_com * s - p.hinge_damping * theta_dot
        return (accel * den + mlc * gravity_torque) / p.hinge_inertia - (
            p.pole_mass * p.pole_com * s * theta_dot**2
        )

    @functools.cached_property
    def capture(self) -> CartPoleLQR:
        """The capture's discrete LQR of the nominal model linearised about upright,
        zero-order hold over the control period (``F = -K z``, ``z = (x, theta, x',
        theta')``)."""
        g = self.gains
        return CartPoleLQR(self.params, self.control_period, tuple(g.lqr_weights), g.lqr_effort)

    @property
    def capture_gain(self) -> np.ndarray:
        """The capture LQR's gain ``K``: ``(4,)``, or ``(n, 4)`` for a per-run model."""
        return self.capture.gain

    def _a_max(self):
        p = self.params
        return self.gains.accel_fraction * self.force_limit / (p.cart_mass + p.pole_mass)

    def _overrun(self, x, x_dot, margin) -> np.ndarray:
        """Whether full braking (``a_max``) would stop the cart within ``margin`` of an end."""
        stop = x + x_dot * np.abs(x_dot) / (2 * self._a_max())
        return (np.abs(stop) > self.track_limit - margin) & (x * x_dot > 0)

    def _lean(self, x, x_dot, push) -> np.ndarray:
        """The balance law's lean ``theta_ref`` (rad) for the outer loop's ``push``: limited
        to ``lean_max``, and up to ``brake_lean`` while the cart would overrun its track
        (a steady lean ``b`` decelerates the cart by about ``g tan b``)."""
        g = self.gains
        lean = -np.clip(push, -g.lean_max, g.lean_max)
        if self.track_limit is None:
            return lean
        room = np.maximum(self.track_limit - g.track_margin - np.abs(x), 1e-3)
        need = np.arctan(x_dot**2 / (2 * self.params.gravity * room))
        overrun = (x * x_dot > 0) & (need > g.lean_max) & (g.brake_lean > g.lean_max)
        return np.where(overrun, -np.sign(x) * np.minimum(need, g.brake_lean), lean)

    def _swing_accel(self, x, x_dot, theta, rate_sign, energy) -> np.ndarray:
        """Cart acceleration of the swing-up; ``energy`` (J) is what the pump drives to 0."""
        g, a_max = self.gains, self._a_max()
        direction = np.sign(rate_sign * np.cos(theta))
        direction = np.where(direction == 0, 1.0, direction)  # kick off from rest
        pump = np.clip(g.energy_gain * energy * direction, -a_max, a_max)
        accel = np.clip(pump - g.cart_kx * x - g.cart_kv * x_dot, -a_max, a_max)
        if self.track_limit is not None:  # heading for an end: brake
            brake = self._overrun(x, x_dot, g.track_margin)
            accel = np.where(brake, -np.sign(x_dot) * a_max, accel)
        return accel

    def _modes(self, state: SwingUpState, x, x_dot, theta, theta_dot):
        """The mode of this period, and the lean the capture holds (rad)."""
        g = self.gains
        mode = state.mode.copy()
        near = np.abs(theta) < g.capture_angle
        if self.swingup_mode == "plan":  # a plan is tracked until it holds the pole up
            near &= (state.plan_step >= state.plan_up) | (state.plan_step < 0)
        mode[(mode == SWING) & near] = CAPTURE
        captured = self._lean(x, x_dot, g.capture_lean * (g.lean_kx * x + g.lean_kv * x_dot))
        settled = (np.abs(theta - captured) < g.balance_angle) & (
            np.abs(theta_dot) < g.balance_rate
        )
        mode[(mode == CAPTURE) & settled] = BALANCE
        mode[np.abs(theta) > g.release_angle] = SWING
        if self.track_limit is not None and np.any(g.capture_brake > 0):
            give_up = (mode == CAPTURE) & (g.capture_brake > 0)
            mode[give_up & self._overrun(x, x_dot, g.capture_brake)] = SWING
        return mode, captured

    def step(
        self,
        state: SwingUpState,
        t: float,
        y: np.ndarray,
        y_dot: np.ndarray,
        ref: tuple[float, float, float],
        plant_state: np.ndarray,
    ) -> tuple[ControlOutput, SwingUpState]:
        g = self.gains
        x, x_dot = plant_state[:, 0], plant_state[:, 2]
        theta = wrap_angle(y)
        theta_dot = y_dot
        mode, captured = self._modes(state, x, x_dot, theta, theta_dot)
        balancing = mode != SWING

        xi = np.where(mode == BALANCE, state.cart_integral, 0.0)
        push = g.lean_kx * x + g.lean_kv * x_dot + g.lean_ki * xi
        # conditional integration: no further while the lean is at its limit, nor far out
        held = ((np.abs(push) >= g.lean_max) & (push * x > 0)) | (np.abs(x) > g.lean_zone)
        xi = np.where((mode == BALANCE) & ~held, xi + x * self.control_period, xi)
        theta_ref = np.where(mode == BALANCE, self._lean(x, x_dot, push), captured)
        fresh = state.mode == SWING  # the balance law starts afresh on capture
        inner = ControllerState(
            np.where(fresh, 0.0, state.integral), np.where(fresh, 0.0, state.twist)
        )
        if self.balance.needs_plant_state:  # a full-state law (the LQR) centres the cart
            out, new = self.balance.step(inner, t, theta, theta_dot, (0.0, 0.0, 0.0), plant_state)
        else:
            out, new = self.balance.step(inner, t, theta, theta_dot, (theta_ref, 0.0, 0.0))
        # the sign of theta' flips only once theta' leaves the dead band (sensor noise)
        rate_sign = np.where(
            np.abs(theta_dot) > g.rate_deadband, np.sign(theta_dot), state.rate_sign
        )
        weight = theta_dot * np.cos(theta)  # the pumping power's factor, e' = -x'' weight / g
        energy, observed, loss, swept = self._energy(
            state, theta, theta_dot, mode, rate_sign, x_dot, weight
        )
        accel = self._swing_accel(x, x_dot, theta, rate_sign, energy)
        swing = self.force_for_acceleration(accel, theta, theta_dot)
        plans = {name: getattr(state, name) for name in PLAN_FIELDS}
        if self.planner is not None:
            planned, plans = self._track(state, mode, np.stack([x, theta, x_dot, theta_dot], -1))
            # the plan's force is the net one; a run that left its plan pumps
            tracking = plans["plan_step"] >= 0
            swing = np.where(tracking, planned - self.slider_damping * x_dot, swing)
        law, law_eq, law_sw = out.u, out.u_eq, out.u_sw
        if g.capture_lqr:
            z = np.stack([x, theta, x_dot, theta_dot], axis=-1)
            lqr = mode == CAPTURE
            law = np.where(lqr, self.capture.command(z), law)
            law_eq, law_sw = np.where(lqr, law, law_eq), np.where(lqr, 0.0, law_sw)
        damping = self.slider_damping * x_dot
        force = np.clip(
            np.where(balancing, law, swing) + damping, -self.force_limit, self.force_limit
        )
        u_eq = np.where(balancing, law_eq, swing) + damping
        u_sw = np.where(balancing, law_sw, 0.0)
        s = np.where(balancing, out.s, np.nan)
        integral = np.where(balancing, new.integral, 0.0)
        twist = np.where(balancing, new.twist, 0.0)
        if self.gains.energy_observer:  # the losses over the coming period
            period = self.control_period
            observed = observed - loss * theta_dot**2 * period
            swept = swept + theta_dot**2 * period
        return (
            ControlOutput(force, u_eq, u_sw, s, mode),
            SwingUpState(
                integral, mode, observed, rate_sign, loss, swept, xi, x_dot, weight, twist, **plans
            ),
        )

    def _track(
        self, state: SwingUpState, mode: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The plan's force of this period for each run swinging up, planning first where a
        run has no plan or its plan ran out; with the plans after this period (the
        :data:`PLAN_FIELDS` of :class:`SwingUpState`).

        A run released from a capture or the balance pumps energy until the next capture,
        as a run that left its plan does: a capture fails where the plant is not the
        model, and a new plan on the same model fares no better than the pump there (the
        same successes over the envelopes' draws, for a fraction of the work). With
        ``plan_departure=inf`` (the pump never takes over) it plans afresh."""
        planner = self.planner
        count = planner.periods
        step = state.plan_step.copy()
        forces, states = state.plan_forces.copy(), state.plan_states.copy()
        gains, up = state.plan_gains.copy(), state.plan_up.copy()
        alpha = state.plan_alpha.copy()

        def adopt(rows: np.ndarray, plan) -> None:
            """Runs ``rows`` track ``plan`` from its first period."""
            forces[rows], states[rows], gains[rows] = plan.forces, plan.states, plan.gains
            up_time = np.nan_to_num(plan.up_time, nan=count * self.control_period)
            up[rows] = np.round(up_time / self.control_period).astype(np.int64)
            step[rows] = 0
            alpha[rows] = 1.0 if plan.step is None else plan.step

        swinging = mode == SWING
        released = swinging & (state.mode != SWING)
        if np.isfinite(self.plan_departure):  # the pump takes a released run over
            step[released] = PUMPING
            released[:] = False
        fresh = swinging & ((step == NO_PLAN) | (step >= count) | released)
        due = swinging & ~fresh & (step >= self.replan_every)
        if self.swingup_mode == "mpc" and due.any():  # the plan shifted to now, improved
            ahead = np.arange(count)[None, :] + step[due, None]
            shifted = np.take_along_axis(forces[due], np.minimum(ahead, count - 1), axis=1)
            warm = np.where(ahead < count, shifted, 0.0)
            # the line search starts where the last one ended, allowed to grow twofold
            first = np.minimum(2.0 * alpha[due], 1.0)
            adopt(due, planner.replan(z[due], warm, self.replan_iterations, first_step=first))
        if fresh.any():
            adopt(fresh, planner.plan(z[fresh]))
        force = np.zeros(z.shape[0])
        runs = np.flatnonzero(swinging & (step >= 0))
        if runs.size:
            k = step[runs]
            offset = z[runs] - states[runs, k]
            offset[:, 1] = wrap_angle(offset[:, 1])
            feedback = np.einsum("ni,ni->n", gains[runs, k], offset)
            force[runs] = forces[runs, k] + feedback
            step[runs] = k + 1
            # a plant the plan no longer describes, or a cart heading for its track's end:
            # the pump (and its braking) takes over until capture
            left = np.abs(offset[:, 1]) > self.plan_departure
            if self.track_limit is not None and np.isfinite(self.plan_departure):
                left |= self._overrun(z[:, 0], z[:, 2], self.gains.track_margin)[runs]
            step[runs[left]] = PUMPING
        plans = dict(zip(PLAN_FIELDS, (step, forces, states, gains, up, alpha), strict=True))
        return force, plans

    def _energy(self, state: SwingUpState, theta, theta_dot, mode, rate_sign, x_dot, weight):
        """The energy the pump drives to 0 (J) and the observer's state.

        With ``energy_observer`` the normalised energy ``e = E / (m g l)`` is taken from
        the angle at each apex (``theta' = 0``, where ``e = cos theta - 1`` whatever the
        pole's mass and inertia), and carried between apexes by the pumping power,
        ``e' = -x'' theta' cos theta / g`` with the cart's measured acceleration (the change
        of the measured ``x'`` over the period), which needs no model parameter, less a
        viscous loss ``b theta'^2``. The loss rate ``b`` is learned: at each apex, what the
        observer over-predicted is divided by ``int theta'^2 dt`` over the half swing and
        added to ``b`` (hinge damping and friction show this way). Without the observer the
        model's energy is used (exact only for the nominal pendulum).
        """
        g, p = self.gains, self.params
        mgl = p.pole_mass * p.gravity * p.pole_com
        model = self.energy(theta, theta_dot)
        if not g.energy_observer:
            return model - g.energy_margin * mgl, state.energy, state.loss, state.swept
        previous, last, loss, swept = state.energy, state.rate_sign, state.loss, state.swept
        # what the cart's measured acceleration pumped over the last period (trapezoid)
        mean_weight = 0.5 * (state.weight + weight)
        previous = previous - (x_dot - state.cart_rate) * mean_weight / p.gravity
        swinging = (state.mode == SWING) & (mode == SWING)
        apex = (rate_sign != last) & (last != 0) & swinging & ~np.isnan(previous)
        missed = previous - model / mgl  # > 0: the pole lost more than the observer knew
        with np.errstate(divide="ignore", invalid="ignore"):
            learned = np.clip(loss + 0.7 * missed / swept, 0.0, 1.0)
        loss = np.where(apex & (swept > 1.0), learned, loss)
        reset = apex | np.isnan(previous) | ~swinging
        observed = np.where(reset, model / mgl, previous)
        swept = np.where(reset, 0.0, swept)
        return (observed - g.energy_margin) * mgl, observed, loss, swept
