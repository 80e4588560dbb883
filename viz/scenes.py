"""The plant as a picture: the cart-pole in 3-D from the model's own geoms, the tank's
outline, level and inflow, or the Van der Pol state."""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr
from mujoco.batch import Batch

from smcsim.result import SimResult
from smcsim.viz.style import GREY, PALETTE, shade, times

__all__ = ["log_scene"]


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
    index = [times(result, i)]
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
        indexes=[times(result, i)],
        columns=rr.LineStrips2D.columns(strips=strips),
    )
    inflow = result.applied[i, :nv]
    top = np.tile([0.0, -height - 25.0], (nv, 1))
    vectors = np.stack([np.zeros(nv), inflow / 400.0 * 20.0], axis=1)
    rec.log(f"scene/{label}/inflow", rr.Arrows2D.from_fields(colors=color, radii=0.4), static=True)
    rec.send_columns(
        f"scene/{label}/inflow",
        indexes=[times(result, i)],
        columns=rr.Arrows2D.columns(origins=top, vectors=vectors),
    )


def _state_scene(rec, result: SimResult, i: int, label: str, color: np.ndarray) -> None:
    nv = int(result.valid_samples[i])
    points = np.stack([result.state[i, :nv, 0], -result.state[i, :nv, 1]], axis=1)
    rec.log(
        f"scene/{label}/trajectory",
        rr.LineStrips2D([points], colors=shade(color, 0.6), radii=0.002),
        static=True,
    )
    rec.log(f"scene/{label}/state", rr.Points2D.from_fields(colors=color, radii=0.01), static=True)
    rec.send_columns(
        f"scene/{label}/state",
        indexes=[times(result, i)],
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
    """The plant as a picture, as its family's view (``result.meta["scene"]``) asks: the
    cart-pole in 3-D from ``model``'s own geoms (``mujoco``), the tank's level and inflow in
    2-D (``vessel``), or the state (x1, -x2) in 2-D (``state``, also for a run without a
    scene)."""
    scene = result.meta.get("scene", "state")
    if scene == "mujoco":
        if model is None:
            raise ValueError("log_scene needs the compiled MuJoCo model for a MuJoCo run")
        _cartpole_scene(rec, result, i, model, label)
    elif scene == "vessel":
        _tank_scene(rec, result, i, label, color)
    else:
        _state_scene(rec, result, i, label, color)
