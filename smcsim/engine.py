"""The batched closed-loop engine: one call simulates ``n`` runs, batch axis first.

Each control period: the controller (vectorised over the batch) computes ``u`` from the
sampled state, the actuator clips it, and the plant advances ``n_substeps`` physics steps
with ``u`` held (zero-order hold). MuJoCo plants step in one ``Batch.rollout`` call per
period; analytic plants in one compiled fixed-step RK4 call. A run that diverges or
leaves its track is marked, keeps its data up to that point (NaN after) and is no longer
stepped; the others go on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields, replace
from typing import Protocol

import numpy as np

from smcsim.controllers import ControllerState, ControlOutput
from smcsim.disturbances import Disturbance, NoDisturbance
from smcsim.references import Reference
from smcsim.result import SimResult, Status

__all__ = ["RUNAWAY", "simulate", "substeps"]

RUNAWAY = 1e6  # a state or control beyond this magnitude counts as diverged


class Controller(Protocol):
    def init(self, n: int) -> ControllerState: ...

    def step(
        self,
        state: ControllerState,
        t: float,
        y: np.ndarray,
        y_dot: np.ndarray,
        ref: tuple[float, float, float],
    ) -> tuple[ControlOutput, ControllerState]: ...


def substeps(control_period: float, physics_step: float) -> int:
    """Physics steps per control period; ``ValueError`` unless an integer multiple."""
    if not (control_period > 0 and physics_step > 0):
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


class _AnalyticStepper:
    def __init__(self, plant, x0: np.ndarray, h: float) -> None:
        self.plant, self.h = plant, h

    def advance(self, ids, x, u, d, k0):
        x_new = (
            self.plant.advance(x, u, d, k0, self.h) if ids is None else self._sub(ids, x, u, d, k0)
        )
        return x_new, np.zeros(x.shape[0], dtype=bool)

    def _sub(self, ids, x, u, d, k0):
        return _select_params(self.plant, ids).advance(x, u, d, k0, self.h)


def _select_params(plant, ids: np.ndarray):
    """The plant restricted to runs ``ids`` (its batched parameters sliced)."""
    params = plant.params
    picked = {}
    for f in fields(params):
        value = getattr(params, f.name)
        arr = np.asarray(value)
        picked[f.name] = arr[ids] if arr.ndim == 1 else value
    return replace(plant, params=replace(params, **picked))


def simulate(
    plant,
    controller: Controller,
    *,
    x0: np.ndarray,
    duration: float,
    control_period: float,
    physics_step: float,
    reference: Reference,
    disturbance: Disturbance | None = None,
    control_limits: tuple[float, float] | None = None,
    track_limit: float | None = None,
    progress: Callable[[float], None] | None = None,
    output_units: str = "",
    control_units: str = "",
    mode_names: tuple[str, ...] = ("control",),
    meta: dict | None = None,
) -> SimResult:
    """Simulate ``x0.shape[0]`` closed-loop runs for ``duration`` s.

    ``x0`` is ``(n, nx)`` in the plant's state order. ``control_limits`` (lo, hi) clips the
    command; ``track_limit`` (m) marks a cart-pole run ``left_track`` once ``|x|`` comes
    within 1 mm of it. ``progress`` is called with the fraction done, about 20 times.
    """
    x0 = np.atleast_2d(np.asarray(x0, dtype=np.float64))
    if not np.all(np.isfinite(x0)):
        raise ValueError("x0 must be finite")
    if not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration}")
    nsub = substeps(control_period, physics_step)
    nt = round(duration / control_period)
    if nt < 1:
        raise ValueError(f"duration ({duration} s) must be at least one control_period")
    n, nx = x0.shape
    disturbance = disturbance or NoDisturbance()
    if hasattr(disturbance, "reset"):
        disturbance.reset(n)
    stepper = (
        plant.start(x0, physics_step)
        if hasattr(plant, "start")
        else _AnalyticStepper(plant, x0, physics_step)
    )
    oi, vi = plant.output_index, plant.velocity_index

    time = np.arange(nt) * control_period
    state = np.full((n, nt, nx), np.nan)
    rec = {
        k: np.full((n, nt), np.nan)
        for k in (
            "output",
            "reference",
            "error",
            "sliding",
            "control",
            "control_eq",
            "control_sw",
            "applied",
            "disturbance",
        )
    }
    mode = np.zeros((n, nt), dtype=np.int8)
    status = [Status.OK] * n
    valid = np.full(n, nt, dtype=np.int64)
    alive = np.ones(n, dtype=bool)

    x = x0.copy()
    cstate = controller.init(n)
    lo, hi = control_limits if control_limits is not None else (-np.inf, np.inf)
    report_every = max(1, nt // 20)

    def end(runs: np.ndarray, k: int, why: Status) -> None:
        for i in np.flatnonzero(runs):
            status[i] = why
            valid[i] = k
        alive[runs] = False

    for k in range(nt):
        t = time[k]
        y = x[:, oi]
        y_dot = x[:, vi] if vi is not None else np.zeros(n)
        ref = reference.sample(t)
        out, cstate = controller.step(cstate, t, y, y_dot, ref)
        applied = np.clip(out.u, lo, hi)
        dmeans = disturbance.means(k * nsub, physics_step, nsub, n)

        state[alive, k] = x[alive]
        rec["output"][alive, k] = y[alive]
        rec["reference"][alive, k] = ref[0]
        rec["error"][alive, k] = ref[0] - y[alive]
        rec["sliding"][alive, k] = out.s[alive]
        rec["control"][alive, k] = out.u[alive]
        rec["control_eq"][alive, k] = out.u_eq[alive]
        rec["control_sw"][alive, k] = out.u_sw[alive]
        rec["applied"][alive, k] = applied[alive]
        rec["disturbance"][alive, k] = dmeans[alive].mean(axis=1)
        if getattr(out, "mode", None) is not None:
            mode[alive, k] = out.mode[alive]
        bad_u = alive & ~(np.abs(applied) < RUNAWAY)
        if bad_u.any():
            end(bad_u, k + 1, Status.DIVERGED)
        if not alive.any():
            break
        if alive.all():
            x_new, failed = stepper.advance(None, x, applied, dmeans, k * nsub)
            x = x_new
        else:
            ids = np.flatnonzero(alive)
            x_new, failed_sub = stepper.advance(ids, x[ids], applied[ids], dmeans[ids], k * nsub)
            x[ids] = x_new
            failed = np.zeros(n, dtype=bool)
            failed[ids] = failed_sub
        runaway = alive & (failed | ~np.all(np.abs(x) < RUNAWAY, axis=1))
        if runaway.any():
            end(runaway, k + 1, Status.DIVERGED)
        if track_limit is not None:
            off = alive & (np.abs(x[:, 0]) >= track_limit - 1e-3)
            if off.any():
                end(off, k + 1, Status.LEFT_TRACK)
        if progress is not None and (k + 1) % report_every == 0:
            progress((k + 1) / nt)

    boundary = getattr(controller, "boundary_layer", np.nan)
    return SimResult(
        time=time,
        state=state,
        mode=mode,
        status=tuple(status),
        valid_samples=valid,
        control_period=control_period,
        physics_step=physics_step,
        state_names=tuple(plant.state_names),
        boundary_layer=np.broadcast_to(np.asarray(boundary, dtype=np.float64), (n,)).copy(),
        control_limits=control_limits,
        track_limit=track_limit,
        output_units=output_units,
        control_units=control_units,
        mode_names=mode_names,
        meta=dict(meta or {}),
        **rec,
    )
