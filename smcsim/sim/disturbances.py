"""Disturbances ``d(t)``, evaluated as exact means over integration sub-steps.

The engines hold ``d`` constant over each physics sub-step of length ``h`` at its mean
``(1/h) int d dt``, so an impulse keeps its literal area whatever the step, a pulse of
any width integrates exactly, and a sine is sampled without aliasing. Every class offers
``means(k0, h, nsub, n) -> (n, nsub)``, where sub-step ``j`` spans
``[(k0 + j) h, (k0 + j + 1) h)``: integer step indices keep the steps contiguous;
:func:`columns` gives the same sub-step-major, one column for all runs where they share it.

The paper's ``1000 delta(10 t)`` equals ``100 delta(t)`` (``delta(a t) = delta(t) / a``): an
:class:`Impulse` of area 100. It is realised on the first sub-step at or after its time
(height ``area / h``); :class:`Pulse` is the realistic finite version.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from smcsim._validate import check_range

__all__ = [
    "Disturbance",
    "Impulse",
    "NoDisturbance",
    "Noise",
    "Pulse",
    "SensorNoise",
    "SineDisturbance",
    "StepDisturbance",
    "Sum",
    "columns",
    "means_at",
]


class Disturbance(Protocol):
    def means(self, k0: int, h: float, nsub: int, n: int) -> np.ndarray:
        """Mean of ``d`` over ``[(k0 + j) h, (k0 + j + 1) h)`` for ``j < nsub``, ``(n, nsub)``."""
        ...

    def reset(self, n: int) -> None:
        """Start ``n`` runs afresh (a stateless disturbance does nothing)."""
        ...


class _Stateless:
    """A disturbance that is a function of time: ``_mean`` gives its sub-step means,
    ``(nsub,)`` when every run sees the same, else ``(n, nsub)``."""

    def reset(self, n: int) -> None:
        """Nothing to restart."""

    def _mean(self, k0: int, h: float, nsub: int) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def means(self, k0: int, h: float, nsub: int, n: int) -> np.ndarray:
        return np.broadcast_to(self._mean(k0, h, nsub), (n, nsub)).copy()


def columns(disturbance: Disturbance, k0: int, h: float, nsub: int, n: int) -> np.ndarray:
    """The means of :meth:`Disturbance.means` sub-step-major: ``(nsub, n)``, or
    ``(nsub, 1)`` where every run sees the same disturbance (no per-run copy is made).
    Always a new C-ordered, writable array."""
    global _last_shared
    if isinstance(disturbance, _Stateless):
        key = None
        if dataclasses.is_dataclass(disturbance) and type(disturbance).__hash__ is not None:
            try:
                key = (disturbance, k0, h, nsub)
                hash(key)
            except TypeError:  # per-run (array) parameters
                key = None
        cached = _last_shared
        if key is not None and cached is not None and cached[0] == key:
            return cached[1].copy()
        mean = np.asarray(disturbance._mean(k0, h, nsub), dtype=np.float64)
        if mean.ndim == 1:
            table = mean.reshape(nsub, 1).copy()
            if key is not None:
                _last_shared = (key, table.copy())
            return table
        return np.broadcast_to(mean, (n, nsub)).T.copy()
    return np.asarray(disturbance.means(k0, h, nsub, n), dtype=np.float64).T.copy()


def means_at(disturbance: Disturbance, k0: np.ndarray, h: float, nsub: int) -> np.ndarray:
    """The sub-step means of ``n`` runs each on its own clock: run ``i``'s over physics
    steps ``k0[i] ... k0[i] + nsub - 1``, ``(n, nsub)`` (an environment's runs restart
    their episodes at different times). A disturbance that is no function of time (white
    noise) draws as :meth:`Disturbance.means` does."""
    k0 = np.asarray(k0, dtype=np.int64)
    n = k0.size
    if isinstance(disturbance, _Stateless):
        return np.broadcast_to(disturbance._mean(k0[:, None], h, nsub), (n, nsub)).copy()
    if isinstance(disturbance, Sum):
        out = np.zeros((n, nsub))
        for part in disturbance.parts:
            out += means_at(part, k0, h, nsub)
        return out
    return np.asarray(disturbance.means(0, h, nsub, n), dtype=np.float64)


# the last shared table and its key: a tuning run's calls all draw the same one
_last_shared: tuple[tuple, np.ndarray] | None = None


def _edges(k0: int, h: float, nsub: int) -> tuple[np.ndarray, np.ndarray]:
    k = k0 + np.arange(nsub)
    return k * h, (k + 1) * h


@dataclass(frozen=True)
class NoDisturbance(_Stateless):
    def _mean(self, k0: int, h: float, nsub: int) -> np.ndarray:
        return np.zeros(nsub)


@dataclass(frozen=True)
class SineDisturbance(_Stateless):
    """``amplitude sin(omega t + phase)``, omega in rad/s (the paper's ``10 sin t``)."""

    amplitude: float
    omega: float = 1.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        check_range(np.ravel(self.omega), "dist_omega", low=0.0, low_open=True)

    def _mean(self, k0: int, h: float, nsub: int) -> np.ndarray:
        a, b = _edges(k0, h, nsub)
        w, p = self.omega, self.phase
        return self.amplitude * (np.cos(w * a + p) - np.cos(w * b + p)) / (w * h)


def _overlap(a: np.ndarray, b: np.ndarray, start: float, stop: float) -> np.ndarray:
    return np.clip(np.minimum(b, stop) - np.maximum(a, start), 0.0, None)


@dataclass(frozen=True)
class StepDisturbance(_Stateless):
    """``amplitude`` from ``time`` on (0 before)."""

    amplitude: float
    time: float = 0.0

    def _mean(self, k0: int, h: float, nsub: int) -> np.ndarray:
        a, b = _edges(k0, h, nsub)
        return self.amplitude * _overlap(a, b, self.time, np.inf) / h


@dataclass(frozen=True)
class Pulse(_Stateless):
    """Rectangular pulse of total ``area`` (units of d times s) over ``[time, time + width)``."""

    area: float
    time: float
    width: float

    def __post_init__(self) -> None:
        check_range(self.width, "dist_width", low=0.0, low_open=True)
        check_range(self.time, "dist_time", low=0.0)

    def _mean(self, k0: int, h: float, nsub: int) -> np.ndarray:
        a, b = _edges(k0, h, nsub)
        return self.area / self.width * _overlap(a, b, self.time, self.time + self.width) / h


@dataclass(frozen=True)
class Impulse(_Stateless):
    """Dirac impulse ``area delta(t - time)``: all of ``area`` on the sub-step holding ``time``."""

    area: float
    time: float

    def __post_init__(self) -> None:
        check_range(self.time, "dist_time", low=0.0)

    def _mean(self, k0: int, h: float, nsub: int) -> np.ndarray:
        # the sub-step whose span holds ``time`` (a time on an edge opens the later step)
        index = int(np.floor(self.time / h + 1e-9))
        hit = (k0 + np.arange(nsub)) == index
        return np.where(hit, self.area / h, 0.0)


def run_streams(seed: int, streams: np.ndarray | None, n: int) -> list[np.random.Generator]:
    """One generator per run seeded with ``(seed, stream)``; ``streams`` ``None``: ``0..n-1``."""
    ids = range(n) if streams is None else (int(s) for s in np.broadcast_to(streams, (n,)))
    return [np.random.default_rng([seed, i]) for i in ids]


@dataclass
class Noise:
    """Additive white noise: i.i.d. normal with std ``std`` held over each sub-step.

    Run ``i`` draws from its own stream seeded with ``(seed, streams[i])`` (``streams``
    ``None``: ``(seed, i)``), so a run's noise does not depend on the batch it is in.
    Stateful: :meth:`reset` restarts the streams.
    """

    std: float
    seed: int = 0
    streams: np.ndarray | None = None
    _rngs: list[np.random.Generator] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        check_range(self.std, "noise_std", low=0.0)

    def reset(self, n: int) -> None:
        self._rngs = run_streams(self.seed, self.streams, n)

    def means(self, k0: int, h: float, nsub: int, n: int) -> np.ndarray:
        if len(self._rngs) != n:
            self.reset(n)
        return self.std * np.stack([rng.standard_normal(nsub) for rng in self._rngs])


@dataclass(frozen=True)
class SensorNoise:
    """White measurement noise: what the controller reads is the state plus noise.

    ``std`` ``(nx,)`` or ``(n, nx)`` per measured state (its units), held over each control
    period; run ``i`` draws from the stream ``(seed, streams[i])`` of a generator apart from
    the disturbance's (a third seed word, 1), so its noise does not depend on its batch.
    """

    std: np.ndarray
    seed: int = 0
    streams: np.ndarray | None = None

    def draw(self, nt: int, n: int) -> np.ndarray:
        """``(nt, n, nx)`` noise of ``nt`` control periods."""
        std = np.broadcast_to(np.asarray(self.std, dtype=np.float64), (n, np.shape(self.std)[-1]))
        ids = range(n) if self.streams is None else np.broadcast_to(self.streams, (n,))
        out = np.empty((nt, n, std.shape[1]))
        for j, i in enumerate(ids):
            rng = np.random.default_rng([self.seed, int(i), 1])
            out[:, j] = rng.standard_normal((nt, std.shape[1])) * std[j]
        return out


@dataclass(frozen=True)
class Sum:
    """Sum of disturbances."""

    parts: tuple[Disturbance, ...]

    def means(self, k0: int, h: float, nsub: int, n: int) -> np.ndarray:
        out = np.zeros((n, nsub))
        for part in self.parts:
            out += part.means(k0, h, nsub, n)
        return out

    def reset(self, n: int) -> None:
        for part in self.parts:
            part.reset(n)
