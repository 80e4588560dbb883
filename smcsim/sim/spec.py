"""A simulation, fully specified: :class:`SimSpec` is what :func:`smcsim.simulate` runs.

A scenario's builder (:mod:`smcsim.scenarios`) makes one from validated parameters; a
user may also make one by hand. Every fact is checked once, here: the initial states
must be finite and as wide as the plant's state, the control period an integer
multiple of the physics step, the duration at least one period.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from smcsim._validate import substeps
from smcsim.plants.base import NominalModel, Plant
from smcsim.sim.disturbances import Disturbance, NoDisturbance, SensorNoise
from smcsim.sim.references import Reference

__all__ = ["SimSpec"]


@dataclass(frozen=True)
class SimSpec:
    """``n`` closed-loop runs of one plant.

    ``plant`` is the "true" plant (per-run parameters allowed), ``nominal`` the model a
    model-based controller is built on (``None`` for a plant without one), ``x0`` the
    ``(n, nx)`` initial states in the plant's state order, ``input_sign`` the sign of the
    plant's input gain at the operating point (for a model-free PID). Times in s; the
    limits in control units (``control_limits``) and m (``track_limit``, a cart-pole's
    half track as the controller knows it; ``true_track_limit`` ``(n,)`` the physical one
    where it differs, which ends a run ``left_track`` once ``|x|`` comes within
    ``track_margin`` m of it).

    ``delay`` ``(n,)``: whole physics steps between a command and the actuator (``None``:
    none; the actuator holds 0 before the first command arrives). ``sensor_noise``: noise
    on what the controller reads (the recorded states stay the true ones).
    """

    plant: Plant
    x0: np.ndarray
    duration: float
    control_period: float
    physics_step: float
    reference: Reference
    nominal: NominalModel | None = None
    disturbance: Disturbance = field(default_factory=NoDisturbance)
    control_limits: tuple[float, float] | None = None
    track_limit: float | None = None
    output_units: str = ""
    control_units: str = ""
    input_sign: float = 1.0
    meta: Any = field(default_factory=lambda: MappingProxyType({}))
    delay: np.ndarray | None = None
    sensor_noise: SensorNoise | None = None
    true_track_limit: np.ndarray | None = None
    track_margin: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.plant, Plant):
            raise ValueError(f"plant must implement smcsim.plants.base.Plant, got {self.plant!r}")
        x0 = np.atleast_2d(np.asarray(self.x0, dtype=np.float64))
        width = len(self.plant.state_names)
        if x0.ndim != 2 or x0.shape[1] != width:
            raise ValueError(
                f"x0 must have shape (n, {width}) for states {', '.join(self.plant.state_names)}, "
                f"got {np.shape(self.x0)}"
            )
        if not np.all(np.isfinite(x0)):
            raise ValueError("x0 must be finite")
        object.__setattr__(self, "x0", x0)
        if not 0 < self.duration < np.inf:
            raise ValueError(
                f"duration must be a finite number of seconds > 0, got {self.duration}"
            )
        substeps(self.control_period, self.physics_step)
        if self.nt < 1:
            raise ValueError(f"duration ({self.duration} s) must be at least one control_period")
        if self.input_sign not in (-1.0, 1.0):
            raise ValueError(f"input_sign must be -1 or +1, got {self.input_sign!r}")
        if self.control_limits is not None:
            lo, hi = self.control_limits
            if not lo < hi:
                raise ValueError(f"control_limits must be (lo, hi) with lo < hi, got {(lo, hi)}")
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))
        n = x0.shape[0]
        if self.delay is not None:
            delay = np.broadcast_to(np.asarray(self.delay), (n,))
            if np.any(delay < 0) or np.any(delay != np.round(delay)):
                raise ValueError("delay must be whole physics steps >= 0")
            object.__setattr__(self, "delay", delay.astype(np.int64))
        if self.sensor_noise is not None:
            std = np.asarray(self.sensor_noise.std, dtype=np.float64)
            if std.shape[-1] != width or not np.all(np.isfinite(std) & (std >= 0)):
                raise ValueError(
                    f"sensor noise std must be finite, >= 0, one per state ({width}), "
                    f"got shape {std.shape}"
                )
        if not 0.0 <= self.track_margin < np.inf:
            raise ValueError(f"track_margin must lie in [0, inf) m, got {self.track_margin}")
        if self.true_track_limit is not None:
            track = np.broadcast_to(np.asarray(self.true_track_limit, dtype=np.float64), (n,))
            if not np.all(track > 0):
                raise ValueError("true_track_limit must be > 0 m")
            object.__setattr__(self, "true_track_limit", track.copy())

    @property
    def n(self) -> int:
        """Number of runs."""
        return self.x0.shape[0]

    @property
    def end_of_track(self) -> float | np.ndarray | None:
        """Where a run's cart leaves its track (m): the physical ``true_track_limit``
        ``(n,)`` where it differs from the controller's, else ``track_limit``."""
        return self.track_limit if self.true_track_limit is None else self.true_track_limit

    @property
    def nsub(self) -> int:
        """Physics steps per control period."""
        return substeps(self.control_period, self.physics_step)

    @property
    def nt(self) -> int:
        """Control periods simulated."""
        return round(self.duration / self.control_period)
