"""Reference signals ``y_r(t)`` with their first two derivatives (the same for every run)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from smcsim._validate import check_range

__all__ = ["Constant", "Reference", "Sine", "Steps", "table"]


class Reference(Protocol):
    """A reference signal. A reference may also define ``samples(t)``, the same values
    at an array of times as a ``(len(t), 3)`` table, which :func:`table` then uses."""

    def sample(self, t: float) -> tuple[float, float, float]:
        """``(y_r, y_r', y_r'')`` at time ``t`` in seconds."""
        ...


def table(reference: Reference, time: np.ndarray) -> np.ndarray:
    """``(y_r, y_r', y_r'')`` at each of ``time`` (s): a ``(len(time), 3)`` float table,
    computed at once where the reference has ``samples``, else sample by sample."""
    time = np.asarray(time, dtype=np.float64)
    samples = getattr(reference, "samples", None)
    if samples is not None:
        out = np.array(samples(time), dtype=np.float64)
    else:
        out = np.array([reference.sample(float(t)) for t in time], dtype=np.float64)
    return out.reshape(time.size, 3)


@dataclass(frozen=True)
class Constant:
    """A set point."""

    value: float = 0.0

    def sample(self, t: float) -> tuple[float, float, float]:
        return float(self.value), 0.0, 0.0

    def samples(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros((t.size, 3))
        out[:, 0] = self.value
        return out


@dataclass(frozen=True)
class Sine:
    """``offset + amplitude sin(omega t)``, omega in rad/s (the paper's ``0.1 sin t``)."""

    amplitude: float
    omega: float = 1.0
    offset: float = 0.0

    def sample(self, t: float) -> tuple[float, float, float]:
        a, w = self.amplitude, self.omega
        return (
            self.offset + a * np.sin(w * t),
            a * w * np.cos(w * t),
            -a * w * w * np.sin(w * t),
        )

    def samples(self, t: np.ndarray) -> np.ndarray:
        return np.stack(self.sample(t), axis=1)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Steps:
    """Piecewise-constant set points: ``values[i]`` from ``times[i]`` on (``times[0] = 0``)."""

    times: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.times) != len(self.values) or not self.times:
            raise ValueError("Steps: times and values must be non-empty and of equal length")
        if self.times[0] != 0.0 or any(
            b <= a for a, b in zip(self.times, self.times[1:], strict=False)
        ):
            raise ValueError(f"Steps: times must start at 0 and increase, got {self.times}")
        check_range(np.asarray(self.times), "reference step times", low=0.0)

    def sample(self, t: float) -> tuple[float, float, float]:
        i = int(np.searchsorted(np.asarray(self.times), t, side="right")) - 1
        return float(self.values[max(i, 0)]), 0.0, 0.0

    def samples(self, t: np.ndarray) -> np.ndarray:
        i = np.searchsorted(np.asarray(self.times), t, side="right") - 1
        out = np.zeros((t.size, 3))
        out[:, 0] = np.asarray(self.values, dtype=np.float64)[np.maximum(i, 0)]
        return out
