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

from smcsim._validate import check_kind, check_limits, check_mapping, check_range
from smcsim.control.laws import (
    REACHING_LAWS,
    DiscreteRate,
    ReachingLaw,
    Saturation,
    Sign,
    SlidingSurface,
    SuperTwisting,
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
    """Integral of the error ``z = int e dt`` (units of y times s), ``(n,)``, and the
    super-twisting law's integral part ``v`` (units of s per s; ``None`` or zeros for
    the other laws, which pass it on unchanged)."""

    integral: np.ndarray
    twist: np.ndarray | None = None

    @classmethod
    def zeros(cls, n: int) -> ControllerState:
        return cls(integral=np.zeros(n), twist=np.zeros(n))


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
    is the reaching law: with the super-twisting law ``R`` adds the state ``v`` and
    ``v`` integrates ``-k2 sgn(s)`` at the control period (held, as ``z`` is, while the
    command is saturated the way the step would push it); with the discrete law ``a, b``
    are the period's increment on the nominal model (:meth:`SlidingSurface.rate_split`).
    ``boundary_layer`` is the ``phi`` used to report reaching and Lyapunov metrics,
    whether or not the reaching law saturates. ``control_period`` in s integrates ``z``
    with the rectangle rule, as a sampled controller does; ``windup_limits`` (the
    actuator's) hold ``z`` while the command is saturated in the direction ``z`` would
    push it (:func:`integrate`), ``None`` never (the paper).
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
        if self.reaching_law.discrete and self.reaching_law.period != self.control_period:
            raise ValueError(
                f"the discrete reaching law's period {self.reaching_law.period} s is not the "
                f"control period {self.control_period} s"
            )

    @property
    def hold(self) -> float | np.ndarray:
        """The rate split's ``hold`` (:meth:`SlidingSurface.rate_split`): the discrete
        law's ``Kp T / 2`` at relative degree 2, else 0."""
        if self.reaching_law.discrete:
            return self.surface.hold_gain(self.control_period)
        return 0.0

    def init(self, n: int) -> ControllerState:
        return ControllerState.zeros(n)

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
        a, b = self.surface.rate_split(e, e_dot, ref_top, drift, gain, self.hold)
        law = self.reaching_law
        v = state.twist if state.twist is not None else np.zeros_like(s)
        with np.errstate(divide="ignore", invalid="ignore"):
            u_eq = a / b
            u_sw = -(law(s) + v) / b
        u = u_eq + u_sw
        period, limits = self.control_period, self.windup_limits
        z = integrate(state.integral, e, period, u, np.sign(b), limits)
        # du/dv = -1/b; with k2 = 0 (the memoryless laws) v stays where it is
        v = integrate(v, -law.twist_gain * np.sign(s), period, u, -np.sign(b), limits)
        return ControlOutput(u, u_eq, u_sw, s), ControllerState(integral=z, twist=v)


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
        return ControllerState.zeros(n)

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
        out = ControlOutput(u, u, np.zeros_like(u), np.full_like(u, np.nan))
        return out, ControllerState(z, state.twist)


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
    # super-twisting (ours): Moreno's k1 = 1.5 L^(1/2), k2 = 1.1 L, rounded up, for the
    # paper's disturbances on s' (|d(Kd d)/dt| <= L = 0.8 * 10 * 1 = 8 per s^2)
    "st_k1": 5.0,
    "st_k2": 10.0,
    # Gao's discrete law (ours): q T of the paper's k = 35 at 10 ms; eps above what the
    # paper's disturbances add to s over a period, (Kd + Kp T/2) d_max = 13.25 per s for
    # Kp = 105, Kd = 0.8, T = 10 ms, d_max = 10 (the rate split holds Kp T/2 of it)
    "gao_qt": 0.35,
    "gao_eps": 15.0,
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
    "st_k1",
    "st_k2",
    "gao_qt",
    "gao_eps",
    *CARTPOLE_LQR_KEYS,
    "lqr_q_x_int",
    *ERROR_LQR_KEYS,
    "lqr_r",
)
# "default": each controller's own (pid-smc: power-exponential with sat; smc and
# pid-smc-eq: constant with sign); the reaching law and switching of the sliding laws only
SWITCHINGS = ("default", "sat", "sign")
CHOICE_KEYS = {"switching": SWITCHINGS, "reaching_law": REACHING_LAWS}
SLIDING_CONTROLLERS = ("smc", "pid-smc-eq", "pid-smc")
_SURFACE = {"pid": ("pid_kp", "pid_ki", "pid_kd"), "smc": ("lam",), "lqr": ("lqr_r",)}
_OWN_LAW = {"smc": "constant", "pid-smc-eq": "constant", "pid-smc": "power-exponential"}
# the gains each reaching law reads (phi where it switches with sat)
LAW_GAINS = {
    "constant": ("ksc",),
    "exponential": ("k", "ksc"),
    "power": ("ksc", "alpha"),
    "power-exponential": ("k", "ksc", "alpha"),
    "super-twisting": ("st_k1", "st_k2"),
    "discrete": ("gao_qt", "gao_eps"),
}


def reaching_law_of(name: str, gains: Mapping[str, object]) -> tuple[str, str]:
    """``(reaching law, switching)`` a sliding controller uses under ``gains`` (their
    ``reaching_law`` and ``switching``, ``default`` being the controller's own).

    ``ValueError`` for a reaching law or switching on a controller without one (``pid``,
    ``lqr``), and for ``sat`` with a law that switches with ``sgn`` by definition
    (super-twisting, discrete)."""
    law = str(gains.get("reaching_law", "default"))
    switching = str(gains.get("switching", "default"))
    if name not in SLIDING_CONTROLLERS:
        if law != "default" or switching != "default":
            raise ValueError(
                f"reaching_law and switching apply to {', '.join(SLIDING_CONTROLLERS)}, "
                f"not {name} (leave them at default)"
            )
        return "", ""
    if law == "default":
        law = _OWN_LAW[name]
    if law in ("super-twisting", "discrete"):
        if switching == "sat":
            raise ValueError(
                f"reaching_law={law} switches with sign by definition: switching "
                "must be default or sign"
            )
        return law, "sign"
    if switching == "default":
        switching = "sat" if name == "pid-smc" else "sign"
    return law, switching


def needed_gains(name: str, gains: Mapping[str, object]) -> tuple[str, ...]:
    """The gains controller ``name`` reads under ``gains``' reaching law and switching."""
    law, _ = reaching_law_of(name, gains)
    if name not in SLIDING_CONTROLLERS:
        return _SURFACE[name]
    surface = _SURFACE["smc"] if name == "smc" else ("kp", "ki", "kd")
    return (*surface, *LAW_GAINS[law], "phi")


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
        integral = gains.get("lqr_q_x_int", 0.0)
        return CartPoleLQR(model.params, period, weights, effort, integral, windup_limits)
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

    Keys used: ``kp, ki, kd`` (``lam`` for ``smc``), ``phi``, ``switching``,
    ``reaching_law`` and the reaching law's own (:data:`LAW_GAINS`: ``k, ksc, alpha``,
    ``st_k1, st_k2`` or ``gao_qt, gao_eps``) for the sliding-mode laws, ``pid_kp,
    pid_ki, pid_kd`` for the PID, and for the LQR ``lqr_r`` with ``lqr_q_x ...
    lqr_q_theta_dot`` (and ``lqr_q_x_int``, the cart's integral, if given) on a cart-pole
    model, ``lqr_q_int, lqr_q_e``
    (and ``lqr_q_e_dot`` at relative degree 2) elsewhere. ``windup_limits``: the
    actuator's limits for conditional integration (``None``: off, as in the paper).
    """
    if name not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    check_mapping(gains, "gains", "gain names to values")
    if not hasattr(model, "relative_degree") or not callable(getattr(model, "affine", None)):
        raise TypeError(f"model must be a nominal model (NominalModel), got {type(model).__name__}")
    check_kind(control_period, "control_period", int | float | np.floating, "a number of seconds")
    check_range(control_period, "control_period", low=0.0, low_open=True)
    check_kind(input_sign, "input_sign", int | float | np.floating, "+1 or -1")
    if input_sign not in (1.0, -1.0):
        raise ValueError(f"input_sign must be +1 or -1, got {input_sign!r}")
    if windup_limits is not None:
        check_limits(windup_limits, "windup_limits")
    check_gains(gains)
    missing = [k for k in needed_gains(name, gains) if k not in gains]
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
    else:
        surface = SlidingSurface(kp=gains["kp"], ki=gains["ki"], kd=gains["kd"], relative_degree=rd)
    law_name, switching_name = reaching_law_of(name, gains)
    law: ReachingLaw
    if law_name == "super-twisting":
        law = SuperTwisting(k1=gains["st_k1"], k2=gains["st_k2"])
    elif law_name == "discrete":
        law = DiscreteRate(qt=gains["gao_qt"], eps=gains["gao_eps"], period=period)
    else:
        switching = Saturation(phi) if switching_name == "sat" else Sign()
        law = make_reaching_law(
            law_name,
            k=gains.get("k", 0.0),
            ksc=gains["ksc"],
            alpha=gains.get("alpha", 0.0),
            switching=switching,
        )
    return SlidingModeController(
        surface=surface,
        reaching_law=law,
        model=model,
        control_period=period,
        boundary_layer=np.asarray(phi, dtype=np.float64),
        windup_limits=windup_limits,
    )
