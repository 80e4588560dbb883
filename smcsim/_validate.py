"""Argument checks shared by every constructor: one clear ``ValueError`` naming the field."""

from __future__ import annotations

from dataclasses import fields, replace
from typing import TypeVar

import numpy as np

P = TypeVar("P")


def as_batch(value: float | np.ndarray, name: str) -> np.ndarray:
    """``value`` as a float64 ``(n,)`` array or a plain float, finite, else ``ValueError``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or an array of numbers, got {value!r}") from None
    if arr.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D batch array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    # plain floats keep scalar arithmetic cheap in the per-step laws
    return float(arr) if arr.ndim == 0 else arr


def check_range(
    value: float | np.ndarray,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> np.ndarray:
    """Check ``low <(=) value <(=) high`` elementwise; return it as a float or array."""
    out = as_batch(value, name)
    arr = np.asarray(out)
    bad = np.zeros(arr.shape, dtype=bool)
    if low is not None:
        bad |= (arr <= low) if low_open else (arr < low)
    if high is not None:
        bad |= (arr >= high) if high_open else (arr > high)
    if np.any(bad):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        left = "(" if low_open or low is None else "["
        right = ")" if high_open or high is None else "]"
        interval = f"{left}{lo}, {hi}{right}"
        shown = arr if arr.ndim == 0 else arr[bad][:3]
        raise ValueError(f"{name} must lie in {interval}, got {shown}")
    return out


def select_rows(params: P, ids: np.ndarray) -> P:
    """A parameter dataclass restricted to runs ``ids``: its ``(n,)`` fields sliced."""
    picked = {}
    for f in fields(params):
        value = getattr(params, f.name)
        if np.ndim(value) == 1:
            picked[f.name] = np.asarray(value)[ids]
    return replace(params, **picked) if picked else params
