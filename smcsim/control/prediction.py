"""Delay compensation (``delay_comp=on``): a law that predicts the state over its known
delay with its nominal model before computing the command.

A command computed at period ``k`` acts from period ``k + D``; the ``D`` commands still
in flight are the law's own last ``D``, which it keeps. Before each step the measured
state is carried ``D`` periods ahead through the nominal model with those commands held
period by period (clipped to the actuator's limits, as the plant gets them; RK4 with
:data:`SUBSTEPS` steps a period), and the wrapped law computes its command on that
prediction, as if there were no delay. The prediction is one compiled call a period
(:func:`smcsim.kernels.predict_output_batch`, and
:func:`smcsim.kernels.predict_cartpole_batch` for a full-state law), held to the numpy
reference by ``tests/control/test_prediction.py``. On the nominal model without disturbance the
prediction is exact to the integrator's error, so the loop is the undelayed one shifted
by ``D`` periods (``tests/control/test_prediction.py``).

A law on the output alone is predicted through ``y^(r) = f + g u`` (the
:class:`~smcsim.plants.base.NominalModel`, ``r`` its relative degree: the tank's level is
first order, ``h' = f + g u``); a full-state law on the cart-pole (the LQR, the swing-up)
through the cart-pole's accelerations. The law tracks the reference where its command
will act, ``D`` periods ahead. Whole periods only: the delay's extra physics steps
(``delay_steps``) are not predicted and are refused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from smcsim import kernels
from smcsim._validate import check_range
from smcsim.plants.base import CompiledNominal, NominalModel
from smcsim.plants.cartpole import CartPoleNominal

__all__ = ["SUBSTEPS", "DelayCompensated", "PredictorState"]

SUBSTEPS = 2  # RK4 steps per control period of the prediction


class PredictorState(NamedTuple):
    """The wrapped law's state, the commands in flight, oldest first ``(n, D)``, and the
    nominal model's parameter rows for its kernel (``None`` for a model without one)."""

    inner: Any
    in_flight: np.ndarray
    rows: np.ndarray | None = None


@dataclass(frozen=True)
class DelayCompensated:
    """``law`` with its measurement predicted ``periods`` control periods ahead.

    ``periods``: the delay in whole periods, a number or ``(n,)`` per run; ``model``: the
    nominal model the prediction uses (a :class:`CartPoleNominal` for a law that needs the
    plant state); ``limits``: the actuator's, applied to the commands in flight;
    ``reference``: the reference as a table of ``(y_r, y_r', y_r'')`` at given times (s),
    ``(len(t), 3)``, so that the law tracks it where its command will act, ``D`` periods
    ahead (``None``: the reference the loop gives, for a set point held over the delay).
    """

    law: Any
    model: NominalModel
    periods: int | np.ndarray
    control_period: float
    limits: tuple[float, float] | None = None
    reference: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self) -> None:
        check_range(self.control_period, "control_period", low=0.0, low_open=True)
        periods = np.asarray(self.periods)
        if periods.size and (np.any(periods < 0) or np.any(periods != np.round(periods))):
            raise ValueError(f"delay_comp: periods must be whole numbers >= 0, got {self.periods}")
        if self.law.needs_plant_state and not isinstance(self.model, CartPoleNominal):
            raise ValueError("delay_comp: a full-state law is predicted on a cart-pole model only")

    @property
    def needs_plant_state(self) -> bool:
        return bool(self.law.needs_plant_state)

    @property
    def mode_names(self) -> tuple[str, ...]:
        return self.law.mode_names

    @property
    def boundary_layer(self):
        return self.law.boundary_layer

    def init(self, n: int) -> PredictorState:
        depth = int(np.max(self.periods)) if np.size(self.periods) else 0
        rows = self.model.row_params(n) if isinstance(self.model, CompiledNominal) else None
        return PredictorState(self.law.init(n), np.zeros((n, depth)), rows)

    def _affine(self, t, y, y_dot, state: PredictorState):
        """The nominal ``(f, g)``: its kernel on the cached rows where it has one (the
        prediction calls it several times a period)."""
        if state.rows is None:
            return self.model.affine(t, y, y_dot)
        kind = self.model.kernel  # type: ignore[attr-defined]
        y, y_dot = np.ascontiguousarray(y), np.ascontiguousarray(y_dot)
        return kernels.affine_batch(kind, y, y_dot, state.rows)

    def _run_periods(self, state: PredictorState) -> np.ndarray:
        """Each run's delay in periods, ``(n,)`` int64 (contiguous, for the kernels)."""
        n = state.in_flight.shape[0]
        return np.ascontiguousarray(np.broadcast_to(np.asarray(self.periods, dtype=np.int64), (n,)))

    def _held(self, state: PredictorState, j: int) -> np.ndarray:
        """The command acting over the ``j``-th predicted period of each run (0 where its
        own delay is shorter: the prediction has already ended there)."""
        periods = self._run_periods(state)
        start = state.in_flight.shape[1] - periods  # each run's oldest command in flight
        column = np.clip(start + j, 0, max(state.in_flight.shape[1] - 1, 0))
        u = state.in_flight[np.arange(column.size), column]
        return np.where(j < periods, u, np.nan)

    def _carry(self, state: PredictorState, q: np.ndarray, v: np.ndarray, accel):
        """``(q, v)`` carried over each run's commands in flight, ``q'' = accel(q, v, u)``
        (RK4, :data:`SUBSTEPS` steps a period); ``q`` and ``v`` are ``(n,)`` or ``(n, k)``."""
        h = self.control_period / SUBSTEPS
        for j in range(state.in_flight.shape[1]):
            u = self._held(state, j)
            active = np.isfinite(u)
            keep = active if q.ndim == 1 else active[:, None]
            u = np.where(active, u, 0.0)

            def rate(q, v, u=u):
                return v, accel(q, v, u)

            for _ in range(SUBSTEPS):
                q_new, v_new = _rk4(rate, q, v, h)
                q, v = np.where(keep, q_new, q), np.where(keep, v_new, v)
        return q, v

    def _carry_first(self, state: PredictorState, y: np.ndarray, rate) -> np.ndarray:
        """``y`` carried over each run's commands in flight, ``y' = rate(y, u)`` (RK4,
        :data:`SUBSTEPS` steps a period): the first-order form of :meth:`_carry`."""
        h = self.control_period / SUBSTEPS
        for j in range(state.in_flight.shape[1]):
            u = self._held(state, j)
            active = np.isfinite(u)
            u = np.where(active, u, 0.0)
            for _ in range(SUBSTEPS):
                k1 = rate(y, u)
                k2 = rate(y + 0.5 * h * k1, u)
                k3 = rate(y + 0.5 * h * k2, u)
                k4 = rate(y + h * k3, u)
                y = np.where(active, y + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0, y)
        return y

    def _predict_output(self, t, y, y_dot, state, compiled: bool = True):
        """``(y, y')`` ahead through ``y^(r) = f + g u`` (``r`` the model's relative degree;
        at 1, ``y' = f + g u`` and ``y'`` stays as given): one compiled call where the model
        has a kernel (``compiled``), else :meth:`_carry` (its reference) in numpy."""
        degree = int(self.model.relative_degree)
        if compiled and state.rows is not None:
            return kernels.predict_output_batch(
                self.model.kernel,  # type: ignore[attr-defined]
                np.ascontiguousarray(y),
                np.ascontiguousarray(y_dot),
                np.ascontiguousarray(state.in_flight),
                self._run_periods(state),
                self.control_period / SUBSTEPS,
                SUBSTEPS,
                state.rows,
                degree,
            )
        if degree == 1:

            def rate(y_now, u):
                f, g = self._affine(t, y_now, y_dot, state)
                return f + g * u

            return self._carry_first(state, y, rate), y_dot

        def accel(y, v, u):
            f, g = self._affine(t, y, v, state)
            return f + g * u

        return self._carry(state, y, y_dot, accel)

    def _predict_state(self, x, state, compiled: bool = True):
        """The cart-pole's ``(x, theta, x', theta')`` ahead through its accelerations: one
        compiled call (``compiled``), else the numpy carry (its reference)."""
        model: CartPoleNominal = self.model  # type: ignore[assignment]
        if compiled and state.rows is not None:
            return kernels.predict_cartpole_batch(
                np.ascontiguousarray(x),
                np.ascontiguousarray(state.in_flight),
                self._run_periods(state),
                self.control_period / SUBSTEPS,
                SUBSTEPS,
                state.rows,
            )

        def accel(q, v, u):
            return np.stack(model.accelerations(q[:, 1], v[:, 1], u), axis=-1)

        q, v = self._carry(state, x[:, :2].copy(), x[:, 2:].copy(), accel)
        return np.concatenate([q, v], axis=1)

    def _reference_ahead(self, t: float, ref):
        """The reference where this period's command acts, ``D`` periods on: one value for
        every run where they share ``D`` (or the reference is constant), else ``(n,)``."""
        if self.reference is None:
            return ref
        periods = np.asarray(self.periods)
        ahead = self.reference(np.atleast_1d(t + periods * self.control_period))
        if periods.ndim == 0 or np.all(ahead == ahead[0]):
            return tuple(float(v) for v in ahead[0])
        return ahead[:, 0], ahead[:, 1], ahead[:, 2]

    def step(self, state: PredictorState, t, y, y_dot, ref, plant_state=None):
        ref = self._reference_ahead(t, ref)
        if self.needs_plant_state:
            predicted = self._predict_state(np.asarray(plant_state, dtype=np.float64), state)
            out, inner = self.law.step(
                state.inner, t, predicted[:, 1], predicted[:, 3], ref, plant_state=predicted
            )
        else:
            y_p, y_dot_p = self._predict_output(
                t, np.asarray(y, dtype=np.float64), np.asarray(y_dot, dtype=np.float64), state
            )
            out, inner = self.law.step(state.inner, t, y_p, y_dot_p, ref)
        in_flight = state.in_flight
        if in_flight.shape[1]:  # the oldest command has reached the actuator: shift it out
            applied = out.u if self.limits is None else np.clip(out.u, *self.limits)
            in_flight = np.concatenate([in_flight[:, 1:], applied[:, None]], axis=1)
        return out, PredictorState(inner, in_flight, state.rows)


def _rk4(rate, q, v, h):
    """One RK4 step of ``(q, v)' = rate(q, v)``."""
    k1q, k1v = rate(q, v)
    k2q, k2v = rate(q + 0.5 * h * k1q, v + 0.5 * h * k1v)
    k3q, k3v = rate(q + 0.5 * h * k2q, v + 0.5 * h * k2v)
    k4q, k4v = rate(q + h * k3q, v + h * k3v)
    return (
        q + h * (k1q + 2 * k2q + 2 * k3q + k4q) / 6.0,
        v + h * (k1v + 2 * k2v + 2 * k3v + k4v) / 6.0,
    )
