"""Argument checks shared by every constructor: one clear ``ValueError`` naming the field."""

from __future__ import annotations

from dataclasses import fields, replace
from typing import TypeVar

import numpy as np

P = TypeVar("P")


def interval(
    low: float | None,
    high: float | None,
    *,
    low_open: bool = False,
    high_open: bool = False,
    allow_inf: bool = False,
) -> str:
    """The allowed interval as printed in error messages, e.g. ``(0, 1e+06]``."""
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    left = "(" if low_open or low is None else "["
    right = ")" if high_open or (high is None and not allow_inf) else "]"
    return f"{left}{lo}, {hi}{right}"


def out_of_range(
    values: np.ndarray,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    allow_inf: bool = False,
) -> np.ndarray:
    """Elementwise: where ``values`` (no NaN) fall outside the interval, or are infinite
    without ``allow_inf``. The test behind :func:`check_range`, for callers that rank
    rather than raise."""
    bad = np.zeros(np.shape(values), dtype=bool)
    if not allow_inf:
        bad |= np.isinf(values)
    if low is not None:
        bad |= (values <= low) if low_open else (values < low)
    if high is not None:
        bad |= (values >= high) if high_open else (values > high)
    return bad


def check_range(
    value: float | np.ndarray,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    allow_nan: bool = False,
    allow_inf: bool = False,
) -> float | np.ndarray:
    """Check ``low <(=) value <(=) high`` elementwise; return it as a float or ``(n,)`` array.

    The one range check of the package: ``ValueError`` naming ``name`` and the allowed
    interval. ``nan`` passes only with ``allow_nan`` (meaning "the default"), ``+-inf``
    only with ``allow_inf`` (a limit, meaning none), and then only inside the interval.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or an array of numbers, got {value!r}") from None
    if arr.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D batch array, got shape {arr.shape}")
    nan = np.isnan(arr)
    if nan.any() and not allow_nan:
        raise ValueError(f"{name} must be a number, got nan")
    values = arr[~nan]
    bad = out_of_range(
        values, low=low, high=high, low_open=low_open, high_open=high_open, allow_inf=allow_inf
    )
    if np.any(bad):
        text = interval(low, high, low_open=low_open, high_open=high_open, allow_inf=allow_inf)
        shown = values[bad][0] if values.ndim else values
        raise ValueError(f"{name} must lie in {text}, got {shown:g}")
    # plain floats keep scalar arithmetic cheap in the per-step laws
    return float(arr) if arr.ndim == 0 else arr


def select_rows(params: P, ids: np.ndarray) -> P:
    """A parameter dataclass restricted to runs ``ids``: its ``(n,)`` fields sliced."""
    picked = {}
    for f in fields(params):
        value = getattr(params, f.name)
        if np.ndim(value) == 1:
            picked[f.name] = np.asarray(value)[ids]
    return replace(params, **picked) if picked else params


def substeps(control_period: float, physics_step: float) -> int:
    """Physics steps per control period; ``ValueError`` unless an integer multiple."""
    if not (0 < control_period < np.inf and 0 < physics_step < np.inf):
        raise ValueError(
            f"control_period and physics_step must be > 0 s, got {control_period}, {physics_step}"
        )
    ratio = control_period / physics_step
    nsub = round(ratio)
    if nsub < 1 or abs(ratio - nsub) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"control_period ({control_period} s) must be an integer multiple of "
            f"physics_step ({physics_step} s)"
        )
    return nsub


# Every size a command or API call takes, as the inclusive range it accepts: a value
# outside is refused before any work starts. The upper ends keep a run within one
# machine's memory and time (the engine's trace limit and a study's rows bound the rest).
SIZES = {
    "particles": (2, 100_000),
    "iters": (1, 10_000),  # MPSO's C2 schedule (eq. 16) overflows past ~14,000
    "subpops": (1, 100_000),
    "samples": (1, 1_000_000),
    "chunk": (1, 100_000),
    "workers": (1, 256),
    "dask_local": (1, 256),
    "threads": (1, 1024),
    "holdout": (1, 1_000_000),
    "holdout_every": (0, 10_000),
    "holdout_seed": (0, 2**63 - 1),
    "seeds": (1, 1000),
    "robust_samples": (0, 1_000_000),  # 0: no robust tuning
}


def check_size(name: str, value: object) -> int:
    """``value`` as a whole number in :data:`SIZES` ``[name]``, else ``ValueError`` naming
    the option (``--name``) and its range."""
    low, high = SIZES[name]
    option = "--" + name.replace("_", "-")
    whole = isinstance(value, int | np.integer) and not isinstance(value, bool)
    if not whole or not low <= value <= high:
        raise ValueError(f"{option} must be a whole number in [{low}, {high}], got {value!r}")
    return int(value)


def check_backend(
    workers: int,
    scheduler: str | None,
    dask_local: int | None,
    threads: int | None,
    connect_timeout: float,
) -> None:
    """Where a tuning run or a study runs: local worker processes, an existing Dask
    ``scheduler`` or a new loopback cluster of ``dask_local`` workers, one at a time, each
    size in range and ``connect_timeout`` in (0, 3600] s; else ``ValueError`` naming the
    options."""
    check_size("workers", workers)
    if threads is not None:
        check_size("threads", threads)
    if scheduler is not None and dask_local is not None:
        raise ValueError("give --scheduler or --dask-local, not both")
    if dask_local is not None:
        check_size("dask_local", dask_local)
    if scheduler is not None and workers != 1:
        raise ValueError("--workers is for local processes; with --scheduler, leave it out")
    if dask_local is not None and workers != 1:
        raise ValueError("give --workers or --dask-local, not both")
    if not (isinstance(connect_timeout, int | float) and 0 < connect_timeout <= 3600):
        raise ValueError(f"--connect-timeout must lie in (0, 3600] s, got {connect_timeout}")


# ----------------------------------------------------------------------------- the API
# The public functions' checks of their arguments' kinds: a ``TypeError`` naming the
# argument and what it takes, before any work (see tests/meta/test_api_inputs.py).


def check_kind(value: object, name: str, kinds: type | tuple[type, ...], what: str) -> None:
    """``TypeError`` naming ``name`` unless ``value`` is one of ``kinds`` (``what`` says
    which, in words)."""
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in _tuple(kinds)):
        raise TypeError(f"{name} must be {what}, got {type(value).__name__} {value!r:.60}")


def _tuple(kinds: type | tuple[type, ...]) -> tuple[type, ...]:
    return kinds if isinstance(kinds, tuple) else (kinds,)


def check_mapping(value: object, name: str, what: str = "names to values") -> None:
    """``TypeError`` unless ``value`` is a mapping (a dict) of ``what``."""
    from collections.abc import Mapping

    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a mapping of {what}, got {type(value).__name__}")


def check_callable(value: object, name: str) -> None:
    if not callable(value):
        raise TypeError(f"{name} must be callable, got {type(value).__name__} {value!r:.60}")


def check_whole(value: object, name: str, low: int = 0, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]``; a bool, a float or a string is refused."""
    whole = isinstance(value, int | np.integer) and not isinstance(value, bool)
    if not whole:
        raise TypeError(f"{name} must be a whole number, got {type(value).__name__} {value!r:.60}")
    if value < low or (high is not None and value > high):
        allowed = f"[{low}, inf)" if high is None else f"[{low}, {high}]"
        raise ValueError(f"{name} must be a whole number in {allowed}, got {value}")
    return int(value)


def check_index(i: object, runs: int, name: str = "i") -> int:
    """A run's index into a batch of ``runs`` runs."""
    return check_whole(i, name, 0, runs - 1)


def check_result(value: object, name: str = "result") -> None:
    """``TypeError`` unless ``value`` is a simulation result."""
    from smcsim.result import SimResult

    if not isinstance(value, SimResult):
        raise TypeError(
            f"{name} must be a SimResult (smcsim.run or smcsim.simulate), got "
            f"{type(value).__name__}"
        )


def check_limits(value: object, name: str) -> tuple[float, float]:
    """A ``(low, high)`` pair of numbers with ``low < high`` (either may be infinite)."""
    try:
        low, high = (float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be a pair (low, high) of numbers, got {value!r:.60}"
        ) from None
    if not low < high:
        raise ValueError(f"{name} must be a pair (low, high) with low < high, got {value!r:.60}")
    return low, high
