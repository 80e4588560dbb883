"""Log :class:`smcsim.SimResult` traces to Rerun (see the package docstring for entity paths)."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from mujoco.batch import Batch

from smcsim.result import SimResult

__all__ = [
    "ENTITY_ROOTS",
    "TIMELINE",
    "blueprint",
    "log_controls",
    "log_events",
    "log_lyapunov",
    "log_phase_portrait",
    "log_run",
    "log_scene",
    "log_sliding",
    "log_states",
]

TIMELINE = "sim_time"
ENTITY_ROOTS = (
    "states",
    "error",
    "sliding",
    "control",
    "disturbance",
    "lyapunov",
    "events",
    "phase",
    "scene",
)
PALETTE = np.array(
    [
        [31, 119, 180],
        [214, 39, 40],
        [44, 160, 44],
        [255, 127, 14],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
    ],
    dtype=np.uint8,
)
GREY = np.array([150, 150, 150], dtype=np.uint8)


def _shade(color: np.ndarray, factor: float) -> np.ndarray:
    return np.clip(color.astype(float) * factor + 255 * (1 - factor) * 0.5, 0, 255).astype(np.uint8)


def _times(result: SimResult, i: int, mask: np.ndarray | None = None) -> rr.TimeColumn:
    t = result.time[: int(result.valid_samples[i])]
    return rr.TimeColumn(TIMELINE, duration=t if mask is None else t[mask])


def _series(
    rec,
    path: str,
    result: SimResult,
    i: int,
    values: np.ndarray,
    *,
    name: str,
    color: np.ndarray,
    width: float = 1.5,
) -> None:
    """A scalar series: styling once as static, the finite samples as one column."""
    nv = int(result.valid_samples[i])
    values = np.asarray(values[:nv], dtype=np.float64)
    finite = np.isfinite(values)
    rec.log(path, rr.SeriesLines(colors=color, names=name, widths=width), static=True)
    if finite.any():
        rec.send_columns(
            path,
            indexes=[_times(result, i, finite)],
            columns=rr.Scalars.columns(scalars=values[finite]),
        )


def _constant(rec, path: str, result: SimResult, value: float, *, name: str) -> None:
    rec.log(path, rr.SeriesLines(colors=GREY, names=name, widths=1.0), static=True)
    t = np.array([result.time[0], result.time[-1]])
    rec.send_columns(
        path,
        indexes=[rr.TimeColumn(TIMELINE, duration=t)],
        columns=rr.Scalars.columns(scalars=np.full(2, value)),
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
    units = f" ({result.output_units})" if result.output_units else ""
    _series(
        rec,
        f"states/{label}/output",
        result,
        i,
        result.output[i],
        name=f"{label} y{units}",
        color=color,
        width=2.0,
    )
    _series(
        rec,
        f"states/{label}/reference",
        result,
        i,
        result.reference[i],
        name=f"{label} y_r{units}",
        color=_shade(color, 0.5),
    )
    if "cart_position_m" in result.state_names:
        _series(
            rec,
            f"states/{label}/cart_position",
            result,
            i,
            result.state_of("cart_position_m")[i],
            name=f"{label} x (m)",
            color=_shade(color, 0.7),
        )
        if result.track_limit is not None:
            _constant(rec, "states/track/upper", result, result.track_limit, name="track +")
            _constant(rec, "states/track/lower", result, -result.track_limit, name="track -")
    _series(rec, f"error/{label}/e", result, i, result.error[i], name=f"{label} e", color=color)
    _series(
        rec,
        f"error/{label}/e_dot",
        result,
        i,
        result.error_rate[i],
        name=f"{label} e'",
        color=_shade(color, 0.5),
    )


def log_sliding(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str,
    color: np.ndarray = PALETTE[0],
) -> None:
    """The sliding variable ``s`` and the boundary layer ``+-phi``."""
    _series(
        rec,
        f"sliding/{label}/s",
        result,
        i,
        result.sliding[i],
        name=f"{label} s",
        color=color,
        width=2.0,
    )
    phi = float(result.boundary_layer[i])
    if np.isfinite(phi):
        _constant(rec, f"sliding/{label}/phi_upper", result, phi, name=f"{label} +phi")
        _constant(rec, f"sliding/{label}/phi_lower", result, -phi, name=f"{label} -phi")


def log_controls(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str,
    color: np.ndarray = PALETTE[0],
) -> None:
    """Control ``u`` with its equivalent and switching parts, the limits and ``d``."""
    units = f" ({result.control_units})" if result.control_units else ""
    _series(
        rec,
        f"control/{label}/u",
        result,
        i,
        result.control[i],
        name=f"{label} u{units}",
        color=color,
    )
    _series(
        rec,
        f"control/{label}/u_eq",
        result,
        i,
        result.control_eq[i],
        name=f"{label} u_eq",
        color=_shade(color, 0.6),
    )
    _series(
        rec,
        f"control/{label}/u_sw",
        result,
        i,
        result.control_sw[i],
        name=f"{label} u_sw",
        color=_shade(color, 0.35),
    )
    _series(
        rec,
        f"control/{label}/applied",
        result,
        i,
        result.applied[i],
        name=f"{label} applied{units}",
        color=color,
        width=2.0,
    )
    if result.control_limits is not None:
        lo, hi = result.control_limits
        _constant(rec, "control/limits/upper", result, hi, name="limit +")
        _constant(rec, "control/limits/lower", result, lo, name="limit -")
    _series(
        rec,
        f"disturbance/{label}/d",
        result,
        i,
        result.disturbance[i],
        name=f"{label} d",
        color=color,
    )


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
    _series(rec, f"lyapunov/{label}/V", result, i, v, name=f"{label} V", color=color)
    _series(
        rec,
        f"lyapunov/{label}/V_dot",
        result,
        i,
        v_dot,
        name=f"{label} V'",
        color=_shade(color, 0.5),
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
        rr.LineStrips2D([points], colors=_shade(color, 0.6), radii=0.002),
        static=True,
    )
    rec.send_columns(
        f"phase/{label}/state",
        indexes=[_times(result, i, finite)],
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


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    return np.concatenate([wxyz[..., 1:], wxyz[..., :1]], axis=-1)


def _geoms(rec: rr.RecordingStream, model: mujoco.MjModel, body: int, path: str) -> None:
    """A body's box and capsule geoms, in its frame, as static shapes."""
    for g in np.flatnonzero(model.geom_bodyid == body):
        kind, size = int(model.geom_type[g]), model.geom_size[g]
        pos, quat = model.geom_pos[g], model.geom_quat[g]
        rgba = (np.clip(model.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
        name = model.geom(g).name or f"geom{g}"
        if kind == int(mujoco.mjtGeom.mjGEOM_BOX):
            shape = rr.Boxes3D(
                half_sizes=[size],
                centers=[pos],
                quaternions=[_xyzw(quat)],
                colors=[rgba],
                fill_mode="solid",
            )
        elif kind in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, quat)
            start = pos - rot.reshape(3, 3) @ np.array([0.0, 0.0, size[1]])
            shape = rr.Capsules3D(
                lengths=[2 * size[1]],
                radii=[size[0]],
                translations=[start],
                quaternions=[_xyzw(quat)],
                colors=[rgba],
            )
        else:
            continue
        rec.log(f"{path}/{name}", shape, static=True)


def _cartpole_scene(rec, result: SimResult, i: int, model: mujoco.MjModel, label: str) -> None:
    nv = int(result.valid_samples[i])
    if nv == 0:
        return
    slider, hinge = model.joint("slider"), model.joint("hinge")
    moving = list(range(1, model.nbody))
    # body poses of every sample at once: one batch of position-stage forward passes
    batch = Batch(model, nv)
    qpos = batch.bind("qpos")
    qpos[:, slider.qposadr[0]] = result.state[i, :nv, 0]
    qpos[:, hinge.qposadr[0]] = result.state[i, :nv, 1]
    xpos_all, xquat_all = batch.bind("xpos"), batch.bind("xquat")  # filled by the next call
    batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)
    xpos, xquat = xpos_all[:, moving], xquat_all[:, moving]
    _geoms(rec, model, 0, "scene/world")
    if result.track_limit is not None:
        ends = [[-result.track_limit, 0, 0], [result.track_limit, 0, 0]]
        rec.log(
            "scene/world/track_limits",
            rr.Boxes3D(
                half_sizes=[[0.01, 0.08, 0.08]] * 2,
                centers=ends,
                colors=[[200, 30, 30]] * 2,
                fill_mode="solid",
            ),
            static=True,
        )
    index = [_times(result, i)]
    for j, b in enumerate(moving):
        path = f"scene/{label}/{model.body(b).name or f'body{b}'}"
        _geoms(rec, model, b, path)
        rec.send_columns(
            path,
            indexes=index,
            columns=rr.Transform3D.columns(translation=xpos[:, j], quaternion=_xyzw(xquat[:, j])),
        )


def _tank_scene(rec, result: SimResult, i: int, label: str, color: np.ndarray) -> None:
    radius, height = 17.5, 70.0  # cm; drawn with y = -level (Rerun's 2-D y points down)
    rec.log(
        "scene/tank/outline",
        rr.LineStrips2D([[[-radius, -height], [0, 0], [radius, -height]]], colors=GREY, radii=0.3),
        static=True,
    )
    nv = int(result.valid_samples[i])
    level = result.output[i, :nv]
    half = radius * level / height
    strips = np.stack([np.stack([-half, -level], 1), np.stack([half, -level], 1)], axis=1)
    rec.log(
        f"scene/{label}/level", rr.LineStrips2D.from_fields(colors=color, radii=0.5), static=True
    )
    rec.send_columns(
        f"scene/{label}/level",
        indexes=[_times(result, i)],
        columns=rr.LineStrips2D.columns(strips=strips),
    )
    inflow = result.applied[i, :nv]
    top = np.tile([0.0, -height - 25.0], (nv, 1))
    vectors = np.stack([np.zeros(nv), inflow / 400.0 * 20.0], axis=1)
    rec.log(f"scene/{label}/inflow", rr.Arrows2D.from_fields(colors=color, radii=0.4), static=True)
    rec.send_columns(
        f"scene/{label}/inflow",
        indexes=[_times(result, i)],
        columns=rr.Arrows2D.columns(origins=top, vectors=vectors),
    )


def _state_scene(rec, result: SimResult, i: int, label: str, color: np.ndarray) -> None:
    nv = int(result.valid_samples[i])
    points = np.stack([result.state[i, :nv, 0], -result.state[i, :nv, 1]], axis=1)
    rec.log(
        f"scene/{label}/trajectory",
        rr.LineStrips2D([points], colors=_shade(color, 0.6), radii=0.002),
        static=True,
    )
    rec.log(f"scene/{label}/state", rr.Points2D.from_fields(colors=color, radii=0.01), static=True)
    rec.send_columns(
        f"scene/{label}/state",
        indexes=[_times(result, i)],
        columns=rr.Points2D.columns(positions=points),
    )


def log_scene(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str,
    model: mujoco.MjModel | None = None,
    color: np.ndarray = PALETTE[0],
) -> None:
    """The plant as a picture: the cart-pole in 3-D from ``model``'s own geoms, the tank's
    level and inflow in 2-D, or the Van der Pol state (x1, -x2) in 2-D."""
    plant = result.meta.get("plant")
    if plant == "cartpole":
        if model is None:
            raise ValueError("log_scene needs the compiled MuJoCo model for a cart-pole run")
        _cartpole_scene(rec, result, i, model, label)
    elif plant == "tank":
        _tank_scene(rec, result, i, label, color)
    else:
        _state_scene(rec, result, i, label, color)


def log_run(
    rec: rr.RecordingStream,
    result: SimResult,
    i: int = 0,
    *,
    label: str | None = None,
    model: mujoco.MjModel | None = None,
    color_index: int = 0,
) -> None:
    """Everything about run ``i`` of ``result`` under ``LABEL`` (default: its controller)."""
    label = label or str(result.meta.get("controller", "run"))
    color = PALETTE[color_index % len(PALETTE)]
    log_states(rec, result, i, label=label, color=color)
    log_sliding(rec, result, i, label=label, color=color)
    log_controls(rec, result, i, label=label, color=color)
    log_lyapunov(rec, result, i, label=label, color=color)
    log_events(rec, result, i, label=label)
    log_phase_portrait(rec, result, i, label=label, color=color)
    log_scene(rec, result, i, label=label, model=model, color=color)


def blueprint(plant: str, *, title: str = "smcsim") -> rrb.Blueprint:
    """The layout: the plant, states, control, sliding variable and phase portrait."""
    if plant == "cartpole":
        scene = rrb.Spatial3DView(origin="/scene", name="cart-pole (3-D)")
    else:
        scene = rrb.Spatial2DView(origin="/scene", name="tank" if plant == "tank" else "state")
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                scene,
                rrb.Spatial2DView(origin="/phase", name="phase portrait (e, -e')"),
                rrb.TextLogView(origin="/events", name="events"),
                column_shares=[2, 2, 1],
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/states", name="states"),
                rrb.TimeSeriesView(origin="/error", name="error"),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/control", name="control"),
                rrb.TimeSeriesView(origin="/sliding", name="sliding variable"),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/lyapunov", name="Lyapunov V, V'"),
                rrb.TimeSeriesView(origin="/disturbance", name="disturbance"),
            ),
            row_shares=[3, 2, 2, 1],
        ),
        collapse_panels=False,
    )


def send_blueprint(rec: rr.RecordingStream, plants: Sequence[str]) -> None:
    rec.send_blueprint(blueprint(plants[0] if plants else "vdp"))
