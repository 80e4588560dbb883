"""Time series, events and the phase portrait of a run, from tables of what to log."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import rerun as rr

from smcsim.result import SimResult
from smcsim.viz.style import GREY, PALETTE, TIMELINE, constant, series, shade, times

__all__ = [
    "CONTROL_SERIES",
    "STATE_SERIES",
    "Series",
    "log_controls",
    "log_events",
    "log_lyapunov",
    "log_phase_portrait",
    "log_sliding",
    "log_states",
    "lyapunov",
]


@dataclass(frozen=True)
class Series:
    """One scalar series of run ``i``: its entity path and legend (``{label}`` is the run's
    label, ``{y}`` and ``{u}`` the output and control units), the shade of the run's colour,
    the line width, and whether the result has it."""

    path: str
    values: Callable[[SimResult, int], np.ndarray]
    name: str
    tint: float = 1.0
    width: float = 1.5
    present: Callable[[SimResult], bool] = lambda result: True


def _has_cart(result: SimResult) -> bool:
    return "cart_position_m" in result.state_names


STATE_SERIES = (
    Series("states/{label}/output", lambda r, i: r.output[i], "{label} y{y}", width=2.0),
    Series("states/{label}/reference", lambda r, i: r.reference[i], "{label} y_r{y}", 0.5),
    Series(
        "states/{label}/cart_position",
        lambda r, i: r.state_of("cart_position_m")[i],
        "{label} x (m)",
        0.7,
        present=_has_cart,
    ),
    Series("error/{label}/e", lambda r, i: r.error[i], "{label} e"),
    Series("error/{label}/e_dot", lambda r, i: r.error_rate[i], "{label} e'", 0.5),
)
SLIDING_SERIES = (Series("sliding/{label}/s", lambda r, i: r.sliding[i], "{label} s", width=2.0),)
CONTROL_SERIES = (
    Series("control/{label}/u", lambda r, i: r.control[i], "{label} u{u}"),
    Series("control/{label}/u_eq", lambda r, i: r.control_eq[i], "{label} u_eq", 0.6),
    Series("control/{label}/u_sw", lambda r, i: r.control_sw[i], "{label} u_sw", 0.35),
    Series("control/{label}/applied", lambda r, i: r.applied[i], "{label} applied{u}", width=2.0),
    Series("disturbance/{label}/d", lambda r, i: r.disturbance[i], "{label} d"),
)


def _log_table(rec, table, result: SimResult, i: int, label: str, color: np.ndarray) -> None:
    y = f" ({result.output_units})" if result.output_units else ""
    u = f" ({result.control_units})" if result.control_units else ""
    for spec in table:
        if spec.present(result):
            series(
                rec,
                spec.path.format(label=label),
                result,
                i,
                spec.values(result, i),
                name=spec.name.format(label=label, y=y, u=u),
                color=shade(color, spec.tint) if spec.tint != 1.0 else color,
                width=spec.width,
            )


def log_states(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str,
    color: np.ndarray = PALETTE[0],
) -> None:
    """Output, reference, error and its rate, and the cart with its track limits."""
    _log_table(rec, STATE_SERIES, result, i, label, color)
    if _has_cart(result) and result.track_limit is not None:
        constant(rec, "states/track/upper", result, result.track_limit, name="track +")
        constant(rec, "states/track/lower", result, -result.track_limit, name="track -")


def log_sliding(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str,
    color: np.ndarray = PALETTE[0],
) -> None:
    """The sliding variable ``s`` and the boundary layer ``+-phi``."""
    _log_table(rec, SLIDING_SERIES, result, i, label, color)
    phi = float(result.boundary_layer[i])
    if np.isfinite(phi):
        constant(rec, f"sliding/{label}/phi_upper", result, phi, name=f"{label} +phi")
        constant(rec, f"sliding/{label}/phi_lower", result, -phi, name=f"{label} -phi")


def log_controls(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str,
    color: np.ndarray = PALETTE[0],
) -> None:
    """Control ``u`` with its equivalent and switching parts, the limits and ``d``."""
    _log_table(rec, CONTROL_SERIES, result, i, label, color)
    if result.control_limits is not None:
        lo, hi = result.control_limits
        constant(rec, "control/limits/upper", result, hi, name="limit +")
        constant(rec, "control/limits/lower", result, lo, name="limit -")


def lyapunov(result: SimResult, i: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``V = s^2 / 2`` and ``V' = s s'`` (forward difference, NaN at the last sample)."""
    s = result.sliding[i]
    s_dot = np.append(np.diff(s) / result.control_period, np.nan)
    return 0.5 * s**2, s * s_dot


def log_lyapunov(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str,
    color: np.ndarray = PALETTE[0],
) -> None:
    v, v_dot = lyapunov(result, i)
    series(rec, f"lyapunov/{label}/V", result, i, v, name=f"{label} V", color=color)
    series(
        rec,
        f"lyapunov/{label}/V_dot",
        result,
        i,
        v_dot,
        name=f"{label} V'",
        color=shade(color, 0.5),
    )


def log_events(rec: rr.RecordingStream, result: SimResult, i: int = 0, *, label: str) -> None:
    """Mode switches and the run's end status as text events."""
    nv = int(result.valid_samples[i])
    mode = result.mode[i, :nv]
    names = result.mode_names
    switch = np.flatnonzero(np.diff(mode)) + 1
    times = [0.0, *result.time[switch]]
    texts = [f"{label}: start in {names[mode[0]] if nv else '?'}"]
    texts += [f"{label}: {names[mode[k - 1]]} -> {names[mode[k]]}" for k in switch]
    levels = ["INFO"] * len(texts)
    if result.status[i].value != "ok":
        times.append(float(result.time[max(nv - 1, 0)]))
        texts.append(f"{label}: run {result.status[i].value}")
        levels.append("WARN")
    rec.send_columns(
        f"events/{label}",
        indexes=[rr.TimeColumn(TIMELINE, duration=times)],
        columns=rr.TextLog.columns(text=texts, level=levels),
    )


def log_phase_portrait(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str,
    color: np.ndarray = PALETTE[0],
) -> None:
    """The (e, e') phase portrait, drawn as (e, -e') so that +e' points up in the y-down view.

    With ``meta['sliding_slope'] = Kp / Kd`` the sliding line ``Kp e + Kd e' = 0`` (the
    surface at ``z = 0``) is drawn too.
    """
    nv = int(result.valid_samples[i])
    e, e_dot = result.error[i, :nv], result.error_rate[i, :nv]
    finite = np.isfinite(e) & np.isfinite(e_dot)
    if not finite.any():
        return
    points = np.stack([e[finite], -e_dot[finite]], axis=1)
    rec.log(
        f"phase/{label}/trajectory",
        rr.LineStrips2D([points], colors=shade(color, 0.6), radii=0.002),
        static=True,
    )
    rec.send_columns(
        f"phase/{label}/state",
        indexes=[times(result, i, finite)],
        columns=rr.Points2D.columns(positions=points),
    )
    rec.log(f"phase/{label}/state", rr.Points2D.from_fields(colors=color, radii=0.01), static=True)
    slope = result.meta.get("sliding_slope")
    if slope:
        # the segment of the line inside the trajectory's own box, so the view keeps its scale
        e_max = float(np.max(np.abs(e[finite]))) or 1.0
        rate_max = float(np.max(np.abs(e_dot[finite]))) or 1.0
        reach = min(e_max, rate_max / slope)
        line = np.array([[-reach, slope * reach], [reach, -slope * reach]])
        rec.log(
            f"phase/{label}/sliding_line",
            rr.LineStrips2D([line], colors=GREY, radii=0.002, labels=f"{label} s = 0"),
            static=True,
        )
