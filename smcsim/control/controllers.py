"""Control laws composed of a sliding surface, a reaching law and a nominal model.

State is explicit: ``init(n) -> state`` and ``step(state, t, y, y_dot, ref) ->
(ControlOutput, state)``; every array has the batch axis first. The laws never import a
plant: they receive a :class:`NominalModel`.

The paper prints a leading minus sign in eqs. 29, 50 and 64; with ``e = y_r - y`` that
sign drives ``s`` away from 0. Here ``u = (a - R(s)) / b`` with ``s' = a - b u`` on the
nominal model (see :meth:`SlidingSurface.rate_split`), so the closed loop realises
``s' = R(s)`` (eq. 23) exactly when model and plant agree and ``d = 0``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, NamedTuple

import numpy as np

from smcsim._validate import check_range
from smcsim.control.laws import (
    REACHING_LAWS,
    ConstantRate,
    PowerRateExponential,
    ReachingLaw,
    Saturation,
    Sign,
    SlidingSurface,
    make_reaching_law,
)
from smcsim.plants.base import NominalModel

if TYPE_CHECKING:
    from smcsim.control.lqr import CartPoleLQR, LinearisingLQR

__all__ = [
    "CONTROLLERS",
    "DEFAULT_GAINS",
    "GAIN_KEYS",
    "OUR_GAINS",
    "PAPER_GAINS",
    "ControlOutput",
    "ControllerState",
    "NominalModel",
    "PIDController",
    "SlidingModeController",
    "build_controller",
    "check_gains",
    "integrate",
]


class ControllerState(NamedTuple):
    """Integral of the error ``z = int e dt`` (units of y times s), ``(n,)``."""

    integral: np.ndarray


class ControlOutput(NamedTuple):
    """Control ``u = u_eq + u_sw`` and the sliding variable, each ``(n,)``.

    For the plain PID, ``u_eq`` is the whole control, ``u_sw`` is 0 and ``s`` is NaN.
    """

    u: np.ndarray
    u_eq: np.ndarray
    u_sw: np.ndarray
    s: np.ndarray
    mode: np.ndarray | None = None


def integrate(
    z: np.ndarray,
    e: np.ndarray,
    period: float,
    u: np.ndarray,
    direction: np.ndarray | float,
    limits: tuple[float, float] | None,
) -> np.ndarray:
    """``z + e T``, with conditional integration under ``limits`` (anti-windup).

    Where the command ``u`` lies beyond a limit and the step would push it further out
    (``direction`` is the sign of ``du/dz``), ``z`` is held; elsewhere, and without
    ``limits``, it is the plain rectangle rule.
    """
    step = e * period
    if limits is None:
        return z + step
    lo, hi = limits
    push = direction * step
    frozen = ((u > hi) & (push > 0)) | ((u < lo) & (push < 0))
    return np.where(frozen, z, z + step)


def _error(
    y: np.ndarray, y_dot: np.ndarray, ref: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    return ref[0] - y, ref[1] - y_dot


@dataclass(frozen=True)
class SlidingModeController:
    """``u = u_eq + u_sw`` with ``u_eq = a / b`` (eq. 20) and ``u_sw = -R(s) / b``.

    ``a`` and ``b`` come from the surface and the nominal model (``s' = a - b u``), ``R``
    is the reaching law. ``boundary_layer`` is the ``phi`` used to report reaching and
    Lyapunov metrics, whether or not the reaching law saturates. ``control_period`` in s
    integrates ``z`` with the rectangle rule, as a sampled controller does;
    ``windup_limits`` (the actuator's) hold ``z`` while the command is saturated in the
    direction ``z`` would push it (:func:`integrate`), ``None`` never (the paper).
    """

    surface: SlidingSurface
    reaching_law: ReachingLaw
    model: NominalModel
    control_period: float
    boundary_layer: float | np.ndarray = 0.5
    windup_limits: tuple[float, float] | None = None

    mode_names: ClassVar[tuple[str, ...]] = ("control",)
    needs_plant_state: ClassVar[bool] = False

    def __post_init__(self) -> None:
        if self.surface.relative_degree != self.model.relative_degree:
            raise ValueError(
                f"surface relative_degree {self.surface.relative_degree} does not match the "
                f"model's {self.model.relative_degree}"
            )
        check_range(self.control_period, "control_period", low=0.0, low_open=True)
        check_range(self.boundary_layer, "phi", low=0.0, low_open=True)

    def init(self, n: int) -> ControllerState:
        return ControllerState(integral=np.zeros(n))

    def step(
        self,
        state: ControllerState,
        t: float,
        y: np.ndarray,
        y_dot: np.ndarray,
        ref: tuple[float, float, float],
    ) -> tuple[ControlOutput, ControllerState]:
        e, e_dot = _error(y, y_dot, ref)
        s = self.surface.value(e, e_dot, state.integral)
        ref_top = ref[2] if self.surface.relative_degree == 2 else ref[1]
        drift, gain = self.model.affine(t, y, y_dot)
        a, b = self.surface.rate_split(e, e_dot, ref_top, drift, gain)
        with np.errstate(divide="ignore", invalid="ignore"):
            u_eq = a / b
            u_sw = -self.reaching_law(s) / b
        u = u_eq + u_sw
        z = integrate(state.integral, e, self.control_period, u, np.sign(b), self.windup_limits)
        return ControlOutput(u, u_eq, u_sw, s), ControllerState(integral=z)


@dataclass(frozen=True)
class PIDController:
    """Plain PID on ``e``: ``u = sgn(g0) (Kp e + Ki z + Kd e')``.

    ``input_sign`` is the sign of the plant's input gain at the operating point (for the
    cart-pole near upright ``g < 0``: pushing the cart forward tips the pole back).
    ``windup_limits``: conditional integration, as for the sliding-mode laws.
    """

    kp: float | np.ndarray
    ki: float | np.ndarray
    kd: float | np.ndarray
    input_sign: float
    control_period: float
    windup_limits: tuple[float, float] | None = None

    mode_names: ClassVar[tuple[str, ...]] = ("control",)
    needs_plant_state: ClassVar[bool] = False
    boundary_layer: ClassVar[float] = float("nan")  # no surface

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", check_range(self.kp, "pid_kp", low=0.0))
        object.__setattr__(self, "ki", check_range(self.ki, "pid_ki", low=0.0))
        object.__setattr__(self, "kd", check_range(self.kd, "pid_kd", low=0.0))
        if self.input_sign not in (-1.0, 1.0):
            raise ValueError(f"input_sign must be -1 or +1, got {self.input_sign!r}")
        check_range(self.control_period, "control_period", low=0.0, low_open=True)

    def init(self, n: int) -> ControllerState:
        return ControllerState(integral=np.zeros(n))

    def step(
        self,
        state: ControllerState,
        t: float,
        y: np.ndarray,
        y_dot: np.ndarray,
        ref: tuple[float, float, float],
    ) -> tuple[ControlOutput, ControllerState]:
        e, e_dot = _error(y, y_dot, ref)
        u = self.input_sign * (self.kp * e + self.ki * state.integral + self.kd * e_dot)
        u = np.broadcast_to(u, y.shape).astype(np.float64)
        z = integrate(
            state.integral, e, self.control_period, u, self.input_sign, self.windup_limits
        )
        return ControlOutput(u, u, np.zeros_like(u), np.full_like(u, np.nan)), ControllerState(z)


# the paper's gains (cart-pole; the tank and Van der Pol change Ki)
PAPER_GAINS: dict[str, float] = {"kp": 105.0, "ki": 4.0, "kd": 0.8, "k": 35.0, "ksc": 1.5}
# our values where the paper gives none: the reaching law's power alpha and boundary
# layer phi, the 1-SMC's surface slope lam and the PID baseline's gains
OUR_GAINS: dict[str, float] = {
    "alpha": 0.5,
    "phi": 0.5,
    "lam": 10.0,
    "pid_kp": 40.0,
    "pid_ki": 10.0,
    "pid_kd": 4.0,
}
# every gain's default: the paper's where it gives one, ours elsewhere
DEFAULT_GAINS: dict[str, float] = {**PAPER_GAINS, **OUR_GAINS}

CONTROLLERS: dict[str, str] = {
    "pid": "plain PID on the error (model-free baseline)",
    "smc": "1-SMC: first-order surface s = lambda e + e', constant switching ksc sign(s)",
    "pid-smc-eq": "PID surface, equivalent control (eq. 20) + constant switching inside "
    "(Kd g)^-1: s' = -ksc sign(s) - Kd d (eq. 25; eq. 24 as printed, without Kd, is this law "
    "with ksc times Kd)",
    "pid-smc": "the paper's law: PID surface, power-rate exponential reaching law, sat(s/phi)"
    " (eq. 29, sign corrected)",
    "lqr": "discrete LQR on the nominal model (ours): full state about upright on the "
    "cart-pole, feedback linearisation with an LQR-designed linear part elsewhere",
}


# the LQR's weights: on the cart-pole's state (x, theta, x', theta'), elsewhere on the
# error's integral, the error and its rate; lqr_r on the command
CARTPOLE_LQR_KEYS = ("lqr_q_x", "lqr_q_theta", "lqr_q_x_dot", "lqr_q_theta_dot")
ERROR_LQR_KEYS = ("lqr_q_int", "lqr_q_e", "lqr_q_e_dot")
GAIN_KEYS = (
    "kp",
    "ki",
    "kd",
    "k",
    "ksc",
    "alpha",
    "phi",
    "lam",
    "pid_kp",
    "pid_ki",
    "pid_kd",
    *CARTPOLE_LQR_KEYS,
    *ERROR_LQR_KEYS,
    "lqr_r",
)
CHOICE_KEYS = {"switching": ("sat", "sign"), "reaching_law": REACHING_LAWS}
_NEEDED = {
    "pid": ("pid_kp", "pid_ki", "pid_kd"),
    "smc": ("lam", "ksc", "phi"),
    "pid-smc-eq": ("kp", "ki", "kd", "ksc", "phi"),
    "pid-smc": ("kp", "ki", "kd", "k", "ksc", "alpha", "phi"),
    "lqr": ("lqr_r",),
}


def _build_lqr(
    model: NominalModel,
    gains: Mapping[str, float | np.ndarray | str],
    period: float,
    windup_limits: tuple[float, float] | None,
) -> CartPoleLQR | LinearisingLQR:
    # lqr builds on this module's state and integration: imported here, not at the top
    from smcsim.control.lqr import CartPoleLQR, LinearisingLQR
    from smcsim.plants.cartpole import CartPoleNominal

    if isinstance(model, CartPoleNominal):
        keys = CARTPOLE_LQR_KEYS
    else:
        keys = ERROR_LQR_KEYS[: model.relative_degree + 1]
    missing = [k for k in keys if k not in gains]
    if missing:
        raise ValueError(f"gains for lqr lack {', '.join(missing)}")
    weights = tuple(gains[k] for k in keys)
    effort = gains["lqr_r"]
    if isinstance(model, CartPoleNominal):
        return CartPoleLQR(model.params, period, weights, effort)
    return LinearisingLQR(model, period, weights, effort, windup_limits)


def check_gains(gains: Mapping[str, object]) -> None:
    """``ValueError`` for a key that is not a gain or choice of the library's laws, or a
    choice outside its allowed values, naming the valid ones."""
    for key, value in gains.items():
        if key in CHOICE_KEYS:
            if value not in CHOICE_KEYS[key]:
                raise ValueError(
                    f"{key} must be one of {', '.join(CHOICE_KEYS[key])}, got {value!r}"
                )
        elif key not in GAIN_KEYS:
            raise ValueError(
                f"unknown gain {key!r}; valid keys: {', '.join((*GAIN_KEYS, *CHOICE_KEYS))}"
            )


def build_controller(
    name: str,
    *,
    model: NominalModel,
    gains: Mapping[str, float | np.ndarray | str],
    control_period: float,
    input_sign: float,
    windup_limits: tuple[float, float] | None = None,
) -> SlidingModeController | PIDController | CartPoleLQR | LinearisingLQR:
    """A controller by CLI name (one of ``CONTROLLERS``) from a flat gain dictionary.

    Keys used: ``kp, ki, kd, k, ksc, alpha, phi, lam, switching, reaching_law`` for the
    sliding-mode laws, ``pid_kp, pid_ki, pid_kd`` for the PID, and for the LQR ``lqr_r``
    with ``lqr_q_x ... lqr_q_theta_dot`` on a cart-pole model, ``lqr_q_int, lqr_q_e``
    (and ``lqr_q_e_dot`` at relative degree 2) elsewhere. ``windup_limits``: the
    actuator's limits for conditional integration (``None``: off, as in the paper).
    """
    if name not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    check_gains(gains)
    missing = [k for k in _NEEDED[name] if k not in gains]
    if missing:
        raise ValueError(f"gains for {name} lack {', '.join(missing)}")
    period = control_period
    if name == "lqr":
        return _build_lqr(model, gains, period, windup_limits)
    if name == "pid":
        return PIDController(
            kp=gains["pid_kp"],
            ki=gains["pid_ki"],
            kd=gains["pid_kd"],
            input_sign=input_sign,
            control_period=period,
            windup_limits=windup_limits,
        )
    phi = gains["phi"]
    rd = model.relative_degree
    if name == "smc":
        # lambda e + e' is the PID surface with Kp = lambda, Kd = 1, Ki = 0; for a
        # relative-degree-one plant the first-order surface is s = e.
        surface = SlidingSurface(
            kp=gains["lam"] if rd == 2 else 1.0, ki=0.0, kd=1.0, relative_degree=rd
        )
        law: ReachingLaw = ConstantRate(eps=gains["ksc"], switching=Sign())
    elif name == "pid-smc-eq":
        surface = SlidingSurface(kp=gains["kp"], ki=gains["ki"], kd=gains["kd"], relative_degree=rd)
        law = ConstantRate(eps=gains["ksc"], switching=Sign())
    else:
        surface = SlidingSurface(kp=gains["kp"], ki=gains["ki"], kd=gains["kd"], relative_degree=rd)
        switching = Saturation(phi) if gains.get("switching", "sat") == "sat" else Sign()
        law_name = str(gains.get("reaching_law", "power-exponential"))
        if law_name == "power-exponential":
            law = PowerRateExponential(
                k=gains["k"], ksc=gains["ksc"], alpha=gains["alpha"], switching=switching
            )
        else:
            law = make_reaching_law(
                law_name, k=gains["k"], ksc=gains["ksc"], alpha=gains["alpha"], switching=switching
            )
    return SlidingModeController(
        surface=surface,
        reaching_law=law,
        model=model,
        control_period=period,
        boundary_layer=np.asarray(phi, dtype=np.float64),
        windup_limits=windup_limits,
    )
