"""What the engine and the laws require of a plant and of a nominal model.

:class:`Plant` is the engine's side: state names, which state is the output and which
its rate, and ``start(x0, physics_step)`` returning a :class:`Stepper` that advances a
batch by one control period. :class:`AnalyticPlant` implements it for the compiled
analytic plants (``kernel`` selects the kernel in :mod:`smcsim.kernels`), which the
engine can also run whole in compiled code; the MuJoCo cart-pole implements it with
``mujoco.batch``. :class:`NominalModel` is what a model-based law believes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from smcsim import kernels

__all__ = [
    "AnalyticPlant",
    "CompiledNominal",
    "NominalModel",
    "Plant",
    "Stepper",
    "columns",
]


class Stepper(Protocol):
    """A batch in flight."""

    def advance(
        self, ids: np.ndarray | None, x: np.ndarray, u: np.ndarray, d: np.ndarray, k0: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Runs ``ids`` (``None``: all) over ``d.shape[1]`` physics steps with ``u`` held
        (``(m,)``; or ``(m, nsub)``, one command per step), from physics step ``k0`` (one
        for all, or ``(m,)``: each run's own clock): their new states ``(m, nx)`` and a
        ``(m,)`` flag of runs the simulator gave up on."""
        ...

    def reconfigure(self, ids: np.ndarray, plant: Plant) -> None:
        """Runs ``ids`` step with the parameters of ``plant`` (the same kind of plant, of
        ``len(ids)`` runs) from now on, the others as before: the runs an environment
        restarts with a new draw."""
        ...

    def place(self, ids: np.ndarray, x: np.ndarray) -> None:
        """Start runs ``ids`` afresh at states ``x (m, nx)``, their clocks at 0."""
        ...


@runtime_checkable
class Plant(Protocol):
    """A simulated plant: the engine's only view of it."""

    state_names: tuple[str, ...]
    output_index: int
    velocity_index: int | None
    kernel: int | None  # a kind of smcsim.kernels for a compiled whole loop, or None

    def output(self, x: np.ndarray) -> np.ndarray:
        """The measured output of states ``(n, nx)``, ``(n,)``."""
        ...

    def row_params(self, n: int, h: float) -> np.ndarray:
        """``(n, k)`` parameter rows of the compiled kernel (only where ``kernel``)."""
        ...

    def start(self, x0: np.ndarray, physics_step: float) -> Stepper: ...


class NominalModel(Protocol):
    """What a model-based law believes: ``y^(r) = f(t, y, y') + g(t, y, y') u``."""

    relative_degree: int

    def affine(self, t: float, y: np.ndarray, y_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(f, g)``, each ``(n,)``."""
        ...


class CompiledNominal:
    """A nominal model whose ``(f, g)`` is kernel ``kernel`` of :mod:`smcsim.kernels`
    on the rows of :meth:`row_params`; subclasses define both."""

    kernel: ClassVar[int]

    def row_params(self, n: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def affine(self, t: float, y: np.ndarray, y_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(f, g)`` shaped like ``y`` (a scalar gives 0-d arrays); per-run parameters
        apply to a ``(n,)`` batch."""
        y, y_dot = np.broadcast_arrays(np.asarray(y, np.float64), np.asarray(y_dot, np.float64))
        flat = np.ascontiguousarray(y).ravel()
        f, g = kernels.affine_batch(
            self.kernel, flat, np.ascontiguousarray(y_dot).ravel(), self.row_params(flat.size)
        )
        return f.reshape(y.shape), g.reshape(y.shape)


@dataclass(frozen=True)
class AnalyticPlant:
    """A compiled analytic plant (a frozen dataclass with a ``params`` field).

    Subclasses set ``kernel``, ``state_names``, ``output_index``, ``velocity_index`` and
    ``row_params``; the stepping is shared. ``nthread`` (keyword only): threads that share
    the runs of a whole compiled loop, 0 for :func:`smcsim.sim.loops.default_threads` (one per
    CPU, fewer for short chunks or few runs).
    """

    nthread: int = field(default=0, kw_only=True)

    def __post_init__(self) -> None:
        if isinstance(self.nthread, bool) or not isinstance(self.nthread, int | np.integer):
            raise ValueError(f"nthread must be a whole number >= 0, got {self.nthread!r}")
        if self.nthread < 0:
            raise ValueError(f"nthread must be >= 0 (0: one per CPU), got {self.nthread}")

    kernel: ClassVar[int]
    state_names: ClassVar[tuple[str, ...]]
    output_index: ClassVar[int] = 0
    velocity_index: ClassVar[int | None] = None

    def row_params(self, n: int, h: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def output(self, x: np.ndarray) -> np.ndarray:
        return x[:, self.output_index]

    def advance(
        self, x: np.ndarray, u: np.ndarray, d: np.ndarray, k0: int | np.ndarray, h: float
    ) -> np.ndarray:
        """States ``(n, nx)`` advanced over ``d.shape[1]`` sub-steps of ``h`` s from physics
        step ``k0`` (one for all runs, or ``(n,)``, each run's own)."""
        return kernels.advance_batch(
            self.kernel,
            np.ascontiguousarray(x, dtype=np.float64),
            np.ascontiguousarray(u, dtype=np.float64),
            np.ascontiguousarray(d, dtype=np.float64),
            clocks(k0, x.shape[0]),
            float(h),
            self.row_params(x.shape[0], h),
        )

    def start(self, x0: np.ndarray, physics_step: float) -> _AnalyticStepper:
        return _AnalyticStepper(self, physics_step, x0.shape[0])


def clocks(k0: int | np.ndarray, n: int) -> np.ndarray:
    """``k0`` as the ``(n,)`` int64 physics-step clocks of ``n`` runs (a scalar: all alike)."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(k0, dtype=np.int64), (n,)))


class _AnalyticStepper:
    """The runs of one batch in flight: the plant's parameter rows made once, those of the
    live runs ``ids`` taken from them each period. The states are the caller's, passed in
    and returned by each call."""

    def __init__(self, plant: AnalyticPlant, h: float, n: int) -> None:
        self.plant, self.h = plant, h
        self.rows = np.ascontiguousarray(plant.row_params(n, h), dtype=np.float64)

    def reconfigure(self, ids: np.ndarray, plant: AnalyticPlant) -> None:
        ids = np.asarray(ids, dtype=np.int64)
        if plant.kernel != self.plant.kernel:
            raise ValueError("reconfigure needs a plant of the same kind")
        self.rows[ids] = plant.row_params(ids.size, self.h)

    def place(self, ids: np.ndarray, x: np.ndarray) -> None:
        """Nothing to do: an analytic run's state and clock are the caller's."""

    def advance(self, ids, x, u, d, k0):
        rows = self.rows if ids is None else self.rows[ids]  # the live runs' parameters
        # one call a period; a command that changes within it (a delay) one per sub-step
        step = kernels.advance_batch if u.ndim == 1 else kernels.advance_batch_split
        x = step(
            self.plant.kernel,
            np.ascontiguousarray(x, dtype=np.float64),
            np.ascontiguousarray(u, dtype=np.float64),
            np.ascontiguousarray(d, dtype=np.float64),
            clocks(k0, x.shape[0]),
            float(self.h),
            rows,
        )
        return x, np.zeros(x.shape[0], dtype=bool)


def named_columns(names: Sequence[str], n: int, **values) -> np.ndarray:
    """``(n, len(names))`` parameter rows of a kernel, column ``j`` the value named
    ``names[j]`` (:data:`smcsim.kernels.MODEL_COLUMNS`, :data:`~smcsim.kernels.PLANT_COLUMNS`);
    a name missing or not a column raises."""
    if set(values) != set(names):
        missing, extra = sorted(set(names) - set(values)), sorted(set(values) - set(names))
        raise ValueError(f"parameter columns {list(names)}: missing {missing}, unknown {extra}")
    return columns(n, *(values[name] for name in names))


def columns(n: int, *values) -> np.ndarray:
    """``(n, len(values))`` float table, each scalar or ``(n,)`` value broadcast to a column."""
    return np.stack(
        [np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)) for v in values], axis=1
    )
