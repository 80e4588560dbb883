"""Swing-up from hanging: energy pumping, sliding-mode capture, and the cart kept on its track.

The paper's law cannot swing the pole up by itself: ``g(theta)`` vanishes at
``theta = +-pi/2`` and the law leaves the cart free (``docs/paper.md``, point 7). This hybrid
controller has three modes, part of the trace:

``swing-up`` (0)
    Åström–Furuta energy pumping. With ``J = I + m l^2`` and ``E = J theta'^2 / 2 +
    m g l (cos theta - 1)`` (0 upright at rest, ``-2 m g l`` hanging), a cart acceleration
    ``a`` gives ``E' = -m l a theta' cos theta``; the command
    ``a = sat(k_E E sign(theta' cos theta), a_max) - k_x x - k_v x'`` drives ``E -> 0`` while
    a spring-damper term recentres the cart, and a braking override keeps the stopping
    distance inside the track. ``a`` becomes a force by the model's inverse dynamics.
``capture`` (1)
    Entered with hysteresis once ``|theta| < capture_angle``: the balance law (PID-SMC by
    default) holds ``theta_ref = 0``. Back to swing-up if ``|theta| > release_angle``.
``balance`` (2)
    Once ``|theta| < balance_angle`` and ``|theta'| < balance_rate``: the balance law tracks a
    lean ``theta_ref = -sat(k_lx x + k_lv x' + k_li int x, lean_max)``, an outer loop that
    brings the cart back to the centre (quasi-static ``x'' ~ g theta``, so ``x'' + g k_lv x' +
    g k_lx x = 0``; the integral overcomes the slider's static friction). This outer loop
    is our extension of the paper's law, which regulates ``theta`` only.

Angles are wrapped to ``(-pi, pi]`` for control. Forces are clipped to the actuator limit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from smcsim._validate import check_range
from smcsim.controllers import ControllerState, ControlOutput, PIDController, SlidingModeController
from smcsim.plants.cartpole import CartPoleParams, wrap_angle

__all__ = ["MODES", "SWINGUP_K", "SwingUpController", "SwingUpGains", "SwingUpState"]

# the balance law's reaching gain k after capture: the paper's k = 35 turns the saturated
# law into a growing relay oscillation under a 10 N limit (see the tests)
SWINGUP_K = 5.0

MODES = ("swing-up", "capture", "balance")
SWING, CAPTURE, BALANCE = 0, 1, 2


@dataclass(frozen=True)
class SwingUpGains:
    """Gains of the swing-up and the mode logic (SI units)."""

    energy_gain: float = 50.0  # k_E, (m/s^2) per J
    accel_fraction: float = 0.9  # a_max as a fraction of force_limit / (M + m)
    cart_kx: float = 6.0  # 1/s^2, recentring spring during swing-up
    cart_kv: float = 3.0  # 1/s, recentring damper during swing-up
    capture_angle: float = 0.35  # rad
    release_angle: float = 0.9  # rad
    balance_angle: float = 0.05  # rad
    balance_rate: float = 0.5  # rad/s
    lean_kx: float = 0.1  # rad/m
    lean_kv: float = 0.2  # rad/(m/s)
    lean_ki: float = 0.0  # rad/(m s), integral of the cart offset (overcomes static friction)
    lean_max: float = 0.15  # rad
    track_margin: float = 0.25  # m kept free at each end of the track
    energy_margin: float = 0.0  # pumping target above upright, a fraction of m g l
    energy_observer: bool = False  # pump on the apex-reset energy observer, not the model

    def __post_init__(self) -> None:
        for name in ("energy_gain", "cart_kx", "cart_kv", "lean_kx", "lean_kv", "lean_ki"):
            check_range(getattr(self, name), name, low=0.0)
        check_range(self.accel_fraction, "accel_fraction", low=0.0, low_open=True, high=1.0)
        check_range(self.capture_angle, "capture_angle", low=0.0, low_open=True, high=np.pi / 2)
        if not self.capture_angle < self.release_angle <= np.pi:
            raise ValueError(
                f"release_angle must lie in (capture_angle, pi] = ({self.capture_angle}, pi], "
                f"got {self.release_angle}"
            )
        check_range(
            self.balance_angle, "balance_angle", low=0.0, low_open=True, high=self.capture_angle
        )
        check_range(self.balance_rate, "balance_rate", low=0.0, low_open=True)
        check_range(self.lean_max, "lean_max", low=0.0, high=0.5)
        check_range(self.track_margin, "track_margin", low=0.0)
        check_range(self.energy_margin, "energy_margin", low=-0.5, high=0.5)


class SwingUpState(NamedTuple):
    integral: np.ndarray  # the balance law's integral of the angle error
    mode: np.ndarray  # int8 per run
    energy: np.ndarray  # the observer's normalised energy E / (m g l) (nan: not yet read)
    rate_sign: np.ndarray  # sign of theta' at the previous period
    loss: np.ndarray  # learned loss rate b / (m g l), per (rad/s)^2 s
    swept: np.ndarray  # integral of theta'^2 since the last apex (rad^2/s)
    cart_integral: np.ndarray  # integral of x in balance mode (m s)


@dataclass(frozen=True)
class SwingUpController:
    """Hybrid swing-up and balance controller for the cart-pole; output is the cart force (N).

    ``params`` is the controller's model, ``balance`` any balance law on ``theta``,
    ``slider_damping`` (N s/m) is compensated in the force. ``track_limit`` (m) of ``None``
    means an unlimited track (the braking override is then off).
    """

    params: CartPoleParams
    balance: SlidingModeController | PIDController
    force_limit: float
    track_limit: float | None = None
    slider_damping: float = 0.0
    gains: SwingUpGains = SwingUpGains()

    needs_plant_state = True
    mode_names = MODES

    def __post_init__(self) -> None:
        check_range(self.force_limit, "force_limit", low=0.0, low_open=True)
        if self.track_limit is not None:
            check_range(self.track_limit, "track_limit", low=0.0, low_open=True)
        check_range(self.slider_damping, "slider_damping", low=0.0)

    @property
    def boundary_layer(self):
        return self.balance.boundary_layer

    @property
    def control_period(self) -> float:
        return self.balance.control_period

    def init(self, n: int) -> SwingUpState:
        return SwingUpState(
            integral=np.zeros(n), mode=np.zeros(n, dtype=np.int8), energy=np.full(n, np.nan),
            rate_sign=np.zeros(n), loss=np.zeros(n), swept=np.zeros(n), cart_integral=np.zeros(n),
        )  # fmt: skip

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

    def _swing_accel(self, x, x_dot, theta, theta_dot, energy) -> np.ndarray:
        """Cart acceleration of the swing-up; ``energy`` (J) is what the pump drives to 0."""
        g, p = self.gains, self.params
        a_max = g.accel_fraction * self.force_limit / (p.cart_mass + p.pole_mass)
        direction = np.sign(theta_dot * np.cos(theta))
        direction = np.where(direction == 0, 1.0, direction)  # kick off from rest
        pump = np.clip(g.energy_gain * energy * direction, -a_max, a_max)
        accel = np.clip(pump - g.cart_kx * x - g.cart_kv * x_dot, -a_max, a_max)
        if self.track_limit is not None:
            room = self.track_limit - g.track_margin
            stop = x + x_dot * np.abs(x_dot) / (2 * a_max)  # where full braking would stop
            brake = (np.abs(stop) > room) & (x * x_dot > 0)  # heading for an end
            accel = np.where(brake, -np.sign(x_dot) * a_max, accel)
        return accel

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
        mode = state.mode.copy()
        near = np.abs(theta) < g.capture_angle
        mode[(mode == SWING) & near] = CAPTURE
        settled = (np.abs(theta) < g.balance_angle) & (np.abs(theta_dot) < g.balance_rate)
        mode[(mode == CAPTURE) & settled] = BALANCE
        mode[np.abs(theta) > g.release_angle] = SWING
        balancing = mode != SWING

        xi = np.where(mode == BALANCE, state.cart_integral, 0.0)
        push = g.lean_kx * x + g.lean_kv * x_dot + g.lean_ki * xi
        lean = -np.clip(push, -g.lean_max, g.lean_max)
        # conditional integration: no further while the lean is at its limit
        held = (np.abs(push) >= g.lean_max) & (push * x > 0)
        xi = np.where((mode == BALANCE) & ~held, xi + x * self.control_period, xi)
        theta_ref = np.where(mode == BALANCE, lean, 0.0)
        integral = np.where(state.mode == SWING, 0.0, state.integral)  # fresh on capture
        out, new = self.balance.step(
            ControllerState(integral), t, theta, theta_dot, (theta_ref, 0.0, 0.0)
        )
        energy, observed, loss, swept = self._energy(state, theta, theta_dot, mode)
        accel = self._swing_accel(x, x_dot, theta, theta_dot, energy)
        swing = self.force_for_acceleration(accel, theta, theta_dot)
        damping = self.slider_damping * x_dot
        force = np.where(balancing, out.u, swing) + damping
        force = np.clip(force, -self.force_limit, self.force_limit)
        u_eq = np.where(balancing, out.u_eq, swing) + damping
        u_sw = np.where(balancing, out.u_sw, 0.0)
        s = np.where(balancing, out.s, np.nan)
        integral = np.where(balancing, new.integral, 0.0)
        if self.gains.energy_observer:  # what the pump adds over the coming period, less losses
            p, period = self.params, self.control_period
            pumped = -accel * theta_dot * np.cos(theta) / p.gravity
            observed = observed + (pumped - loss * theta_dot**2) * period
            swept = swept + theta_dot**2 * period
        return (
            ControlOutput(force, u_eq, u_sw, s, mode),
            SwingUpState(integral, mode, observed, np.sign(theta_dot), loss, swept, xi),
        )

    def _energy(self, state: SwingUpState, theta, theta_dot, mode):
        """The energy the pump drives to 0 (J) and the observer's state.

        With ``energy_observer`` the normalised energy ``e = E / (m g l)`` is taken from
        the angle at each apex (``theta' = 0``, where ``e = cos theta - 1`` whatever the
        pole's mass and inertia), and carried between apexes by the pumping power,
        ``e' = -x'' theta' cos theta / g``, which needs no model parameter, less a viscous
        loss ``b theta'^2``. The loss rate ``b`` is learned: at each apex, what the observer
        over-predicted is divided by ``int theta'^2 dt`` over the half swing and added to
        ``b`` (hinge damping, friction and a weaker push all show this way). Without the
        observer the model's energy is used (exact only for the nominal pendulum).
        """
        g, p = self.gains, self.params
        mgl = p.pole_mass * p.gravity * p.pole_com
        model = self.energy(theta, theta_dot)
        if not g.energy_observer:
            return model - g.energy_margin * mgl, state.energy, state.loss, state.swept
        previous, last, loss, swept = state.energy, state.rate_sign, state.loss, state.swept
        swinging = (state.mode == SWING) & (mode == SWING)
        apex = (np.sign(theta_dot) != last) & (last != 0) & swinging & ~np.isnan(previous)
        missed = previous - model / mgl  # > 0: the pole lost more than the observer knew
        with np.errstate(divide="ignore", invalid="ignore"):
            learned = np.clip(loss + 0.7 * missed / swept, 0.0, 1.0)
        loss = np.where(apex & (swept > 1.0), learned, loss)
        reset = apex | np.isnan(previous) | ~swinging
        observed = np.where(reset, model / mgl, previous)
        swept = np.where(reset, 0.0, swept)
        return (observed - g.energy_margin) * mgl, observed, loss, swept
