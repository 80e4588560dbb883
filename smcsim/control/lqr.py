"""Linear-quadratic regulators on the nominal model, sampled with a zero-order hold.

The strong model-based baseline of every plant (``lqr``):

- on the cart-pole, a full-state discrete LQR of the model linearised about upright,
  ``F = -K (x, theta - theta_r, x', theta' - theta_r') - k_i int x dt``, the integral on
  the cart optional (:class:`CartPoleLQR`);
- on the tank and Van der Pol, the feedback-linearising law on the nominal model,
  ``u = (y_r^(r) - f + K xi) / g``, which leaves the error the chain of integrators
  ``e^(r) = -K xi`` with ``xi = (int e, e[, e'])``, and ``K`` the discrete LQR of that
  chain (:class:`LinearisingLQR`). The integral state rejects a constant disturbance.

``K`` minimises ``sum z' Q z + u' R u`` over the sampled loop: the continuous model is
held over the control period (the matrix exponential of ``[[A, B], [0, 0]] T``) and the
discrete algebraic Riccati equation solved (:func:`discrete_lqr`, by the compiled
doubling of :mod:`smcsim.kernels.riccati`, scipy's solver where that does not converge;
the hold of one model and period is computed once). A test checks the gain against a
DARE solved independently, by iterating the Riccati difference equation.

The balance after a swing-up is designed from the model it is given
(:func:`model_weights`, ``balance_design=model``): Bryson's rule on what the balance must
hold and the model's own time scale, so that no weight chosen for one pole makes
another one limit-cycle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from smcsim._validate import check_range
from smcsim.control.controllers import (
    CARTPOLE_LQR_KEYS,
    ControllerState,
    ControlOutput,
    integrate,
)
from smcsim.plants.base import NominalModel
from smcsim.plants.cartpole import CartPoleParams, upright_linearisation, wrap_angle

__all__ = [
    "BALANCE_BANDS",
    "BALANCE_DESIGNS",
    "MODEL_LQR_KEYS",
    "CartPoleLQR",
    "LinearisingLQR",
    "discrete_lqr",
    "model_weights",
    "pole_frequency",
    "solve_dare",
    "zero_order_hold",
]

# how the balance LQR after a swing-up gets its weights: from the model (model_weights),
# or the lqr_q_* and lqr_r given
BALANCE_DESIGNS = ("model", "weights")
# the gains that balance_design=model derives
MODEL_LQR_KEYS = (*CARTPOLE_LQR_KEYS, "lqr_r")
# what the balance after a swing-up may allow (ours): the pole the swing-up's success
# band, |theta| < 0.05 rad; the cart 0.15 m, chosen from 0.1 to 0.4 m over the standard
# envelope's seeds 0 to 2 behind the plan (its success band, 0.1 m, weighs the cart so
# heavily that a capture left far out and fast saturates the motor and leaves the track)
BALANCE_BANDS = (0.15, 0.05)


def pole_frequency(params: CartPoleParams) -> float | np.ndarray:
    """The pole's natural frequency about its hinge, ``sqrt(m g l / J)`` with ``J = I + m
    l^2`` (rad/s): the time scale on which it falls from upright and swings when hanging."""
    return np.sqrt(params.pole_mass * params.gravity * params.pole_com / params.hinge_inertia)


def model_weights(
    params: CartPoleParams, force_limit: float, bands: tuple[float, float] = BALANCE_BANDS
) -> dict[str, float | np.ndarray]:
    """The cart-pole LQR's weights by Bryson's rule on the model (ours): each weight is one
    over the square of what the balance may allow, ``x`` and ``theta`` their ``bands`` (m,
    rad), their rates the bands times :func:`pole_frequency` (what a band becomes over one
    radian of the pole's own motion), and ``F`` the actuator's ``force_limit`` (N). The
    keys are :data:`MODEL_LQR_KEYS`; the values are per run where the model is."""
    check_range(force_limit, "force_limit", low=0.0, low_open=True)
    x_band, theta_band = bands
    check_range(x_band, "x band", low=0.0, low_open=True)
    check_range(theta_band, "theta band", low=0.0, low_open=True)
    omega = pole_frequency(params)
    tolerances = (x_band, theta_band, x_band * omega, theta_band * omega)
    out: dict[str, float | np.ndarray] = {
        key: 1.0 / np.square(tol) for key, tol in zip(CARTPOLE_LQR_KEYS, tolerances, strict=True)
    }
    out["lqr_r"] = 1.0 / float(force_limit) ** 2
    return {k: float(v) if np.ndim(v) == 0 else v for k, v in out.items()}


def zero_order_hold(a: np.ndarray, b: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)`` of ``z' = A z + B u`` with ``u`` held over ``period`` s (each model and
    period computed once in a process: a tuning run's designs share their model)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    key = (a.shape, b.shape, a.tobytes(), b.tobytes(), float(period))
    held = _HELD.get(key)
    if held is None:
        import scipy.linalg  # loaded with the first LQR, not with smcsim

        n, m = b.shape
        block = np.zeros((n + m, n + m))
        block[:n, :n], block[:n, n:] = a, b
        hold = scipy.linalg.expm(block * period)
        if len(_HELD) >= _DESIGNS_KEPT:
            _HELD.clear()
        held = _HELD[key] = (hold[:n, :n], hold[:n, n:])
    return held[0].copy(), held[1].copy()


def solve_dare(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The stabilising solution ``X`` of the discrete algebraic Riccati equation of ``(A, B)``
    with weights ``Q, R``: the compiled doubling (:func:`smcsim.kernels.riccati.dare`), or
    ``scipy.linalg.solve_discrete_are`` where the doubling does not converge."""
    from smcsim.kernels.riccati import dare

    a, b, q, r = (np.ascontiguousarray(m, dtype=float) for m in (a, b, q, r))
    try:
        x, converged = dare(a, b, q, r, DARE_TOL, DARE_MAX_ITER)
    except np.linalg.LinAlgError:
        converged = False
    if converged:
        return x
    import scipy.linalg

    return scipy.linalg.solve_discrete_are(a, b, q, r)


# the doubling's stop (relative change of an iterate) and its most iterations: it converges
# quadratically: 26 iterations cover a closed loop whose slowest pole is at 1 - 1e-6
DARE_TOL = 1e-12
DARE_MAX_ITER = 100


def discrete_lqr(
    a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, period: float
) -> np.ndarray:
    """The gain ``K`` (``u = -K z``) of the discrete LQR of ``z' = A z + B u`` sampled
    with a zero-order hold over ``period``, weights ``Q`` on the state and ``R`` on ``u``."""
    ad, bd = zero_order_hold(a, b, period)
    riccati = solve_dare(ad, bd, q, r)
    return np.linalg.solve(r + bd.T @ riccati @ bd, bd.T @ riccati @ ad)


def _weights(values, count: int, name: str) -> None:
    """Each weight a scalar or ``(n,)`` array, >= 0."""
    if len(values) != count:
        raise ValueError(f"{name} must be {count} weights, got {values!r}")
    for v in values:
        check_range(v, name, low=0.0)


def _rows(*values) -> list[tuple[float, ...]]:
    """The runs' rows of ``values``, each a scalar or ``(n,)``: one design per row."""
    columns = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float)) for v in values))
    return list(zip(*(c.tolist() for c in columns), strict=True))


def _designs(rows: list[tuple[float, ...]], design) -> list[np.ndarray]:
    """``design(row)`` for every row, each distinct row designed once (the runs of a robust
    tuning's point share their weights: its plants differ only where the design does not
    read them), the results kept for the process in :data:`_DESIGNED`."""
    out = []
    for row in rows:
        key = (design.__qualname__, row)
        if key not in _DESIGNED:
            if len(_DESIGNED) >= _DESIGNS_KEPT:
                _DESIGNED.clear()
            _DESIGNED[key] = design(row)
        out.append(_DESIGNED[key])
    return out


# the designs made in this process, by the designing method and its row (with the period),
# and the holds, by the model and the period
_DESIGNED: dict[tuple, np.ndarray] = {}
_HELD: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
_DESIGNS_KEPT = 100_000


def _cart_integral_design(
    ad: np.ndarray, bd: np.ndarray, q: np.ndarray, q_int: float, r: np.ndarray, period: float
) -> np.ndarray:
    """The gain ``(K, k_i)`` of the sampled cart-pole ``(Ad, Bd)`` augmented with the
    cart's integral ``xi[k+1] = xi[k] + T x[k]`` (the rectangle rule the controller
    integrates with), weight ``q_int`` on ``xi``."""
    a5 = np.zeros((5, 5))
    a5[:4, :4] = ad
    a5[4, 0], a5[4, 4] = period, 1.0
    b5 = np.vstack([bd, [[0.0]]])
    q5 = np.zeros((5, 5))
    q5[:4, :4], q5[4, 4] = q, q_int
    riccati = solve_dare(a5, b5, q5, r)
    return np.linalg.solve(r + b5.T @ riccati @ b5, b5.T @ riccati @ a5)[0]


def _cartpole_design(row: tuple[float, ...]) -> np.ndarray:
    """The gain ``(K, k_i)`` of one run: model ``M, m, l, J, g``, the four state weights,
    the effort, the integral's weight, the period."""
    a, b = upright_linearisation(*row[:5])
    q, r, q_int, period = np.diag(row[5:9]), np.array([[row[9]]]), row[10], row[11]
    if q_int > 0:
        ad, bd = zero_order_hold(a, b, period)
        return _cart_integral_design(ad, bd, q, q_int, r, period)
    return np.append(discrete_lqr(a, b, q, r, period)[0], 0.0)


@dataclass(frozen=True)
class CartPoleLQR:
    """Full-state discrete LQR of the cart-pole about upright (``lqr`` on the cart-pole).

    ``params`` is the controller's model; ``weights`` weigh ``(x, theta, x', theta')``
    (SI units), ``integral_weight`` the cart's integral ``int x dt`` (``lqr_q_x_int``; 0:
    no integral, the 4-state design) and ``effort`` ``F^2``. The gain is one per run where
    the model or a weight is per run (a ``(n,)`` array).
    The command regulates the cart to ``x = 0`` as well: it needs the whole plant state.
    With the integral, ``windup_limits`` (the force limits) hold it while the command is
    beyond a limit and would be pushed further (conditional integration).
    """

    params: CartPoleParams
    control_period: float
    weights: tuple = (3.0, 300.0, 10.0, 3.0)
    effort: float | np.ndarray = 0.1
    integral_weight: float | np.ndarray = 0.0
    windup_limits: tuple[float, float] | None = None

    mode_names: ClassVar[tuple[str, ...]] = ("control",)
    needs_plant_state: ClassVar[bool] = True
    boundary_layer: ClassVar[float] = float("nan")

    def __post_init__(self) -> None:
        check_range(self.control_period, "control_period", low=0.0, low_open=True)
        _weights(self.weights, 4, "lqr weights (x, theta, x', theta')")
        check_range(self.effort, "lqr_r", low=0.0, low_open=True)
        check_range(self.integral_weight, "lqr_q_x_int", low=0.0)
        object.__setattr__(self, "_gain", self._design())

    def _design(self) -> np.ndarray:
        p = self.params
        rows = _rows(
            p.cart_mass,
            p.pole_mass,
            p.pole_com,
            p.hinge_inertia,
            p.gravity,
            *self.weights,
            self.effort,
            self.integral_weight,
        )
        gains = _designs([(*row, self.control_period) for row in rows], _cartpole_design)
        return gains[0] if len(gains) == 1 else np.stack(gains)

    @property
    def gain(self) -> np.ndarray:
        """``K``, ``(4,)`` or ``(n, 4)``: ``F = -K z - k_i xi``, ``z = (x, theta, x',
        theta')``."""
        return self._gain[..., :4]  # type: ignore[attr-defined]

    @property
    def integral_gain(self) -> np.ndarray | float:
        """``k_i`` on the cart's integral ``xi = int x dt`` (N/(m s); 0 without one), a float
        or ``(n,)``."""
        k = self._gain[..., 4]  # type: ignore[attr-defined]
        return float(k) if np.ndim(k) == 0 else k

    def init(self, n: int) -> ControllerState:
        return ControllerState.zeros(n)

    def command(self, z: np.ndarray) -> np.ndarray:
        """``F = -K z`` for the states ``z`` ``(n, 4)`` (the integral's term not included)."""
        return -np.sum(self.gain * z, axis=-1)

    def step(
        self,
        state: ControllerState,
        t: float,
        y: np.ndarray,
        y_dot: np.ndarray,
        ref: tuple[float, float, float],
        plant_state: np.ndarray,
    ) -> tuple[ControlOutput, ControllerState]:
        x, x_dot = plant_state[:, 0], plant_state[:, 2]
        z = np.stack([x, wrap_angle(y - ref[0]), x_dot, y_dot - ref[1]], axis=-1)
        k_i = self.integral_gain
        u = self.command(z) - k_i * state.integral
        xi = integrate(state.integral, x, self.control_period, u, -np.sign(k_i), self.windup_limits)
        xi = np.where(k_i == 0, 0.0, xi)
        return ControlOutput(u, u, np.zeros_like(u), np.full_like(u, np.nan)), ControllerState(
            xi, state.twist
        )


def _chain_design(row: tuple[float, ...]) -> np.ndarray:
    """The gain of the error's chain of integrators for one run: the weights on ``(z, e[,
    e'])``, the effort, the period (the chain's order is the weights' count less one)."""
    order = len(row) - 3
    a = np.diag(np.ones(order), 1)
    b = np.zeros((order + 1, 1))
    b[-1, 0] = 1.0
    return discrete_lqr(a, b, np.diag(row[:-2]), np.array([[row[-2]]]), row[-1])[0]


@dataclass(frozen=True)
class LinearisingLQR:
    """Feedback linearisation on the nominal model with an LQR-designed linear part
    (``lqr`` on the tank and Van der Pol).

    ``u = (y_r^(r) - f + k_z z + k_e e + k_d e') / g`` (``k_d`` only for relative degree
    2), ``z = int e dt``; the gains are the discrete LQR of the error's chain of integrators
    with weights ``weights`` on ``(z, e[, e'])`` and ``effort`` on ``e^(r)`` (each a scalar
    or per run, ``(n,)``: then the gains are per run).
    ``windup_limits``: conditional integration, as for the sliding-mode laws.
    """

    model: NominalModel
    control_period: float
    weights: tuple
    effort: float | np.ndarray
    windup_limits: tuple[float, float] | None = None

    mode_names: ClassVar[tuple[str, ...]] = ("control",)
    needs_plant_state: ClassVar[bool] = False
    boundary_layer: ClassVar[float] = float("nan")

    def __post_init__(self) -> None:
        check_range(self.control_period, "control_period", low=0.0, low_open=True)
        rd = self.model.relative_degree
        names = "(int e, e, e')" if rd == 2 else "(int e, e)"
        _weights(self.weights, rd + 1, f"lqr weights {names}")
        check_range(self.effort, "lqr_r", low=0.0, low_open=True)
        object.__setattr__(self, "_gains", self._design())

    def _design(self) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
        rd = self.model.relative_degree  # z' = e, e' = e_dot, (e_dot' = v)
        rows = _designs(
            [(*row, self.control_period) for row in _rows(*self.weights, self.effort)],
            _chain_design,
        )
        k = np.stack(rows)  # (runs, rd + 1)
        k_d = k[:, 2] if rd == 2 else np.zeros(len(rows))
        out = (k[:, 0], k[:, 1], k_d)
        return tuple(float(c[0]) for c in out) if len(rows) == 1 else out  # type: ignore[return-value]

    @property
    def gains(self) -> tuple:
        """``(k_z, k_e, k_d)`` of the command (``k_d = 0`` for relative degree 1), each a
        float or ``(n,)``."""
        return self._gains  # type: ignore[attr-defined]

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
        e, e_dot = ref[0] - y, ref[1] - y_dot
        k_z, k_e, k_d = self.gains
        rd = self.model.relative_degree
        top = ref[2] if rd == 2 else ref[1]
        f, g = self.model.affine(t, y, y_dot)
        linear = k_z * state.integral + k_e * e + (k_d * e_dot if rd == 2 else 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = (top - f + linear) / g
        z = integrate(state.integral, e, self.control_period, u, np.sign(g), self.windup_limits)
        out = ControlOutput(u, u, np.zeros_like(u), np.full_like(u, np.nan))
        return out, ControllerState(z, state.twist)
