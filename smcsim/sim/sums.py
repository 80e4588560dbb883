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

__all__ = ["RunSums", "SumWindows", "from_trace", "row_sums"]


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


def row_sums(a: np.ndarray) -> np.ndarray:
    """The sum of each row of ``a`` ``(n, k)``, added in order. numpy's ``sum`` adds in
    SIMD blocks whose split depends on where a row starts in memory, so a run's cost
    would change in its last bit with the size of its batch; this does not (a point costs
    the same on every backend, bit for bit, and the compiled loop's sums are these)."""
    a = np.atleast_2d(a)
    if a.shape[1] == 0:
        return np.zeros(a.shape[0])
    return np.cumsum(a, axis=1)[:, -1]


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
    column by column in the same order (a sample past a run's end adds 0)."""
    n, nt = error.shape
    valid = np.asarray(valid)
    kept = np.arange(nt)[None, :] < valid[:, None]  # (n, nt): the run's own samples
    e = np.where(kept, error, 0.0)
    u = np.where(kept, applied, 0.0)
    jumps = np.where(kept[:, 1:], np.abs(np.diff(u, axis=1)), 0.0)  # at samples 1 ..
    raw = ks.start_sums(n)
    raw[:, ks.S_E2] = row_sums(e * e)
    raw[:, ks.S_U2] = row_sums(u * u)
    raw[:, ks.S_TV] = row_sums(jumps)
    raw[:, ks.S_LATE] = row_sums(jumps[:, windows.late_from :])
    ended = valid > 0
    raw[ended, ks.S_LAST] = u[ended, valid[ended] - 1]
    if cart is not None:
        raw[:, ks.S_X2] = row_sums(np.where(kept, cart, 0.0) ** 2)
    if windows.w1 > windows.w0:
        window = kept[:, windows.w0 : windows.w1]
        ew = error[:, windows.w0 : windows.w1]
        raw[:, ks.S_MIN] = np.where(window, ew, np.inf).min(axis=1)
        raw[:, ks.S_MAX] = np.where(window, ew, -np.inf).max(axis=1)
    with np.errstate(invalid="ignore"):
        inside = kept & (np.abs(sliding) <= boundary_layer[:, None])
    reached = inside.any(axis=1)
    raw[reached, ks.S_REACH] = inside[reached].argmax(axis=1)
    return raw
