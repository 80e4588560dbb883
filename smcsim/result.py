"""Simulation results: named arrays with the batch axis first, and a per-run status."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

__all__ = ["PER_RUN_FIELDS", "SIGNALS", "SimResult", "Status"]

# per-sample signals of a run, each (n, nt), in the engine's recording order
SIGNALS = (
    "output",
    "reference",
    "error",
    "sliding",
    "control",
    "control_eq",
    "control_sw",
    "applied",
    "disturbance",
    "error_rate",
)
PER_RUN_FIELDS = ("state", *SIGNALS, "mode", "valid_samples", "boundary_layer")


class Status(StrEnum):
    """How a run ended. Anything but ``ok`` keeps its data up to the failure, NaN after."""

    OK = "ok"
    DIVERGED = "diverged"  # non-finite or runaway state or control, or MuJoCo gave up
    LEFT_TRACK = "left_track"  # the cart reached the end of a finite track
    STOPPED = "stopped"  # ended early by the caller's stop rule (e.g. a tuning cost cap)


@dataclass(frozen=True)
class SimResult:
    """A batch of ``n`` closed-loop runs sampled at the ``nt`` control instants.

    Sample ``k`` is taken at ``time[k] = k * control_period``: the state there, and the
    control computed from it and held over ``[time[k], time[k+1])``.

    Arrays (units follow the plant; see ``output_units`` and ``control_units``):
    ``time (nt,)`` s; ``state (n, nt, nx)`` named by ``state_names``; ``output``,
    ``reference``, ``error = reference - output`` (eq. 5), ``sliding`` (``s``, NaN for a
    law without a surface), ``control`` (commanded ``u = u_eq + u_sw``), ``control_eq``,
    ``control_sw``, ``applied`` (what the plant receives: the command after the actuator
    limit and the loop's delay, 0 until the first command arrives, its mean over the
    period where the delay splits one), ``disturbance`` (its mean over the period),
    ``error_rate`` (``e'``, NaN for a first-order plant), ``mode`` (int, see
    ``mode_names``), all ``(n, nt)``.
    """

    time: np.ndarray
    state: np.ndarray
    output: np.ndarray
    reference: np.ndarray
    error: np.ndarray
    sliding: np.ndarray
    control: np.ndarray
    control_eq: np.ndarray
    control_sw: np.ndarray
    applied: np.ndarray
    disturbance: np.ndarray
    error_rate: np.ndarray  # e' = y_r' - y' (NaN for a first-order plant)
    mode: np.ndarray
    status: tuple[Status, ...]
    valid_samples: np.ndarray  # (n,) samples before the run ended early
    control_period: float
    physics_step: float
    state_names: tuple[str, ...]
    boundary_layer: np.ndarray  # (n,) phi, NaN for a law without a surface
    control_limits: tuple[float, float] | None
    track_limit: float | None = None
    output_units: str = ""
    control_units: str = ""
    mode_names: tuple[str, ...] = ("control",)
    meta: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()  # MuJoCo's warnings during the call (see smcsim.plants.mjlog)

    @property
    def n(self) -> int:
        return self.state.shape[0]

    def run(self, i: int) -> SimResult:
        """Run ``i`` as a batch of one."""
        sl = slice(i, i + 1)
        arrays = {name: getattr(self, name)[sl] for name in PER_RUN_FIELDS}
        return SimResult(
            time=self.time,
            status=self.status[sl],
            control_period=self.control_period,
            physics_step=self.physics_step,
            state_names=self.state_names,
            control_limits=self.control_limits,
            track_limit=self.track_limit,
            output_units=self.output_units,
            control_units=self.control_units,
            mode_names=self.mode_names,
            meta=self.meta,
            warnings=self.warnings,
            **arrays,
        )

    def state_of(self, name: str) -> np.ndarray:
        """State component by name, ``(n, nt)``."""
        if name not in self.state_names:
            raise KeyError(f"no state {name!r}; states are {', '.join(self.state_names)}")
        return self.state[:, :, self.state_names.index(name)]
