"""What a tuner's cost reads of a run, without its trace: the running sums of
:mod:`smcsim.kernels.sums`, their numpy reference from a trace (:func:`from_trace`), and
the finished result (:class:`RunSums`).

A run keeps its samples up to the period it ended in (``valid_samples``); its sums cover
those samples, added in sample order (a run's sums do not depend on its batch).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smcsim.kernels import sums as ks
from smcsim.result import Status

__all__ = ["RunSums", "SumWindows", "from_trace"]


@dataclass(frozen=True)
class SumWindows:
    """Which samples the sums' windowed terms read: ``late_from`` the first sample of the
    late part (the steady TV counts its jumps after it), ``[w0, w1)`` the window whose peak
    to peak of the error is kept (empty: ``w0 == w1``)."""

    late_from: int = 0
    w0: int = 0
    w1: int = 0

    @classmethod
    def of(
        cls, time: np.ndarray, late: float = 0.0, window: tuple[float, float] | None = None
    ) -> SumWindows:
        """The windows of sample times ``time`` (s): the late part from ``late`` s, the window
        ``[start, end)`` s (``None``: none), as :func:`smcsim.scenarios.in_final_window`
        takes its samples."""
        after = np.flatnonzero(time >= late)
        late_from = int(after[0]) if after.size else time.size
        if window is None:
            return cls(late_from, 0, 0)
        inside = np.flatnonzero((time >= window[0] - 1e-9) & (time < window[1] - 1e-9))
        if inside.size == 0:
            return cls(late_from, 0, 0)
        return cls(late_from, int(inside[0]), int(inside[-1]) + 1)


@dataclass(frozen=True)
class RunSums:
    """A batch of ``n`` runs of ``nt`` control periods, summed instead of traced.

    Per run ``(n,)``: ``ise`` ``int e^2 dt``; ``effort`` ``int u^2 dt`` of the applied
    control ``u``; ``tv`` ``sum |du|``; ``chatter`` the same after the late part's first
    sample (:class:`SumWindows`); ``cart`` ``int x^2 dt`` of the cart (0 for another
    plant); ``ptp`` the error's peak to peak in the window (NaN: no sample there);
    ``reach`` the time of the first sample inside the boundary layer ``|s| <= phi``
    (``nt dt``: none). Units follow the plant (``output_units``, ``control_units``).
    """

    status: tuple[Status, ...]
    valid_samples: np.ndarray
    nt: int
    control_period: float
    ise: np.ndarray
    effort: np.ndarray
    tv: np.ndarray
    chatter: np.ndarray
    cart: np.ndarray
    ptp: np.ndarray
    reach: np.ndarray
    boundary_layer: np.ndarray
    output_units: str = ""
    control_units: str = ""
    warnings: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return self.valid_samples.size


def finish(raw: np.ndarray, dt: float, nt: int) -> dict[str, np.ndarray]:
    """The terms of :class:`RunSums` from rows of :data:`smcsim.kernels.sums.SUM_COLUMNS`."""
    with np.errstate(invalid="ignore"):
        ptp = raw[:, ks.S_MAX] - raw[:, ks.S_MIN]
    reach = raw[:, ks.S_REACH]
    return {
        "ise": raw[:, ks.S_E2] * dt,
        "effort": raw[:, ks.S_U2] * dt,
        "tv": raw[:, ks.S_TV].copy(),
        "chatter": raw[:, ks.S_LATE].copy(),
        "cart": raw[:, ks.S_X2] * dt,
        "ptp": np.where(np.isfinite(ptp), ptp, np.nan),
        "reach": np.where(reach >= 0.0, reach, nt) * dt,
    }


def from_trace(
    error: np.ndarray,
    applied: np.ndarray,
    sliding: np.ndarray,
    cart: np.ndarray | None,
    valid: np.ndarray,
    boundary_layer: np.ndarray,
    windows: SumWindows,
) -> np.ndarray:
    """The raw sums (rows of :data:`smcsim.kernels.sums.SUM_COLUMNS`) of traced runs:
    ``error``, ``applied``, ``sliding`` and ``cart`` (``None``: no cart) ``(n, nt)``, each run
    up to its ``valid`` samples. The reference of :func:`smcsim.kernels.sums.add_sample`,
    column by column in the same order."""
    n = error.shape[0]
    raw = ks.start_sums(n)
    for i in range(n):
        m = int(valid[i])
        e, u = error[i, :m], applied[i, :m]
        raw[i, ks.S_E2] = _ordered_sum(e * e)
        raw[i, ks.S_U2] = _ordered_sum(u * u)
        jumps = np.abs(np.diff(u))
        raw[i, ks.S_TV] = _ordered_sum(jumps)
        raw[i, ks.S_LATE] = _ordered_sum(jumps[windows.late_from :])
        if m:
            raw[i, ks.S_LAST] = u[-1]
        if cart is not None:
            raw[i, ks.S_X2] = _ordered_sum(cart[i, :m] ** 2)
        w = e[windows.w0 : min(windows.w1, m)]
        if w.size:
            raw[i, ks.S_MIN], raw[i, ks.S_MAX] = w.min(), w.max()
        with np.errstate(invalid="ignore"):
            inside = np.flatnonzero(np.abs(sliding[i, :m]) <= boundary_layer[i])
        if inside.size:
            raw[i, ks.S_REACH] = inside[0]
    return raw


def _ordered_sum(a: np.ndarray) -> float:
    """``a``'s sum added in order (numpy's ``sum`` adds in blocks)."""
    return float(np.cumsum(a)[-1]) if a.size else 0.0
