"""The batched closed-loop engine: one call simulates ``n`` runs, batch axis first.

Each control period: the controller (vectorised over the batch) computes ``u`` from the
sampled state, the actuator clips it, and the plant advances ``n_substeps`` physics steps
with ``u`` held (zero-order hold). MuJoCo plants step in one ``Batch.rollout`` call per
period; analytic plants in one compiled fixed-step RK4 call, or, with a library law, the
whole closed loop compiled, blocks of runs on ``plant.nthread`` threads (results do not
depend on the thread count). A run that diverges or leaves its track is marked, keeps its
data up to that point (NaN after) and is no longer stepped; the others go on.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import pairwise
from typing import Any, Protocol

import numpy as np

from smcsim import disturbances, fused, kernels, mjlog, references
from smcsim._validate import substeps
from smcsim.controllers import ControllerState, ControlOutput
from smcsim.disturbances import Disturbance
from smcsim.plants.cartpole import TRACK_MARGIN_M
from smcsim.references import Reference
from smcsim.result import SIGNALS, SimResult, Status
from smcsim.spec import SimSpec

__all__ = ["RUNAWAY", "Controller", "simulate", "substeps"]

RUNAWAY = kernels.RUNAWAY  # a state or control beyond this magnitude counts as diverged
MAX_TRACE_BYTES = 4 * 2**30  # recorded trace of one call


class Controller(Protocol):
    """A batched control law: explicit state, batch axis first.

    ``control_period`` (s) is the period it integrates its state with; ``mode_names``
    names the values of ``ControlOutput.mode``; ``boundary_layer`` is the ``phi`` used to
    report reaching (NaN without a surface); ``needs_plant_state`` asks for the whole
    plant state as ``plant_state=`` (the swing-up).
    """

    control_period: float
    mode_names: tuple[str, ...]
    needs_plant_state: bool
    boundary_layer: float | np.ndarray

    def init(self, n: int) -> ControllerState: ...

    def step(
        self,
        state: ControllerState,
        t: float,
        y: np.ndarray,
        y_dot: np.ndarray,
        ref: tuple[float, float, float],
    ) -> tuple[ControlOutput, ControllerState]: ...


def _check_controller(spec: SimSpec, controller: Controller) -> None:
    period = getattr(controller, "control_period", None)
    if period is None:
        raise ValueError(f"{type(controller).__name__} has no control_period")
    if abs(period - spec.control_period) > 1e-12 * max(1.0, spec.control_period):
        raise ValueError(
            f"the controller was built for a control period of {period} s but the simulation "
            f"runs at {spec.control_period} s; build it for the simulation's period"
        )


def simulate(
    spec: SimSpec,
    controller: Controller,
    *,
    progress: Callable[[float], None] | None = None,
    compiled: bool | None = None,
) -> SimResult:
    """Simulate the ``spec.n`` closed-loop runs of ``spec`` for ``spec.duration`` s.

    The controller must have been built for ``spec.control_period`` (``ValueError``
    naming both otherwise). ``control_limits`` clips the command; ``track_limit`` marks a
    cart-pole run ``left_track`` once ``|x|`` comes within ``TRACK_MARGIN_M`` of it.
    ``progress`` is called with the fraction done, about 20 times. ``compiled``: compute a
    library law (any reaching law, or the PID) in one compiled call per period, and run an
    analytic plant's whole closed loop compiled (:mod:`smcsim.fused`); ``None`` does so
    where supported, ``True`` insists (``ValueError`` for other controllers), ``False``
    keeps every step in Python/numpy.
    """
    if not isinstance(spec, SimSpec):
        raise ValueError(f"simulate takes a SimSpec, got {type(spec).__name__}")
    _check_controller(spec, controller)
    plant, x0 = spec.plant, spec.x0
    nsub, nt = spec.nsub, spec.nt
    control_period, physics_step = spec.control_period, spec.physics_step
    n, nx = x0.shape
    trace_bytes = 8 * n * nt * (nx + len(SIGNALS) + 1)  # states, signals, mode
    if trace_bytes > MAX_TRACE_BYTES:
        raise ValueError(
            f"{n} runs of {nt} control periods need {trace_bytes / 2**30:.1f} GiB of trace; "
            f"shorten duration, lengthen control_period or split the batch "
            f"(limit {MAX_TRACE_BYTES / 2**30:.0f} GiB)"
        )
    disturbance = spec.disturbance
    disturbance.reset(n)
    time = np.arange(nt) * control_period
    status = [Status.OK] * n
    valid = np.full(n, nt, dtype=np.int64)
    law_compiled = compiled is not False and fused.compilable(controller)
    if compiled and not law_compiled:
        raise ValueError("this controller has no compiled form")
    whole_loop = (
        law_compiled
        and spec.track_limit is None
        and spec.delay is None
        and spec.sensor_noise is None
        and fused.supported(plant, controller)
    )
    # the compiled loop writes each run's samples contiguously (run-major), the Python
    # loop all runs of a period at once (time-major), transposed after
    if whole_loop:
        state_t = np.empty((n, nt, nx))
        signals_t = np.empty((len(SIGNALS), n, nt))
    else:
        state_t = np.empty((nt, n, nx))
        signals_t = np.empty((len(SIGNALS), nt, n))
    mode_t = np.zeros((nt, n), dtype=np.int8)
    loop = _Loop(
        plant=plant,
        controller=fused.CompiledController(controller, n) if law_compiled else controller,
        x0=x0, time=time, nsub=nsub, physics_step=physics_step, reference=spec.reference,
        disturbance=disturbance, control_limits=spec.control_limits,
        track_limit=spec.track_limit if spec.true_track_limit is None else spec.true_track_limit,
        progress=progress, state_t=state_t, signals_t=signals_t, mode_t=mode_t, status=status,
        valid=valid, delay=spec.delay,
        noise=None if spec.sensor_noise is None else spec.sensor_noise.draw(nt, n),
    )  # fmt: skip
    with mjlog.capture() as messages:
        (_run_compiled if whole_loop else _run_python)(loop)

    # runs that ended early keep their samples up to the end, NaN after
    if whole_loop:
        state, rec = state_t, {name: signals_t[j] for j, name in enumerate(SIGNALS)}
    else:
        state = np.ascontiguousarray(state_t.transpose(1, 0, 2))
        rec = {name: np.ascontiguousarray(signals_t[j].T) for j, name in enumerate(SIGNALS)}
    mode = np.ascontiguousarray(mode_t.T)
    for i in np.flatnonzero(valid < nt):
        state[i, valid[i] :] = np.nan
        for buf in rec.values():
            buf[i, valid[i] :] = np.nan
        mode[i, valid[i] :] = 0
    boundary = controller.boundary_layer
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
        control_limits=spec.control_limits,
        track_limit=spec.track_limit,
        output_units=spec.output_units,
        control_units=spec.control_units,
        mode_names=tuple(controller.mode_names),
        meta=_result_meta(spec),
        warnings=mjlog.summarize(messages),
        **rec,
    )


def _result_meta(spec: SimSpec) -> dict[str, Any]:
    """The spec's meta, and ``true_track_limit`` (m, per run) where the physical track
    differs from the controller's."""
    meta = dict(spec.meta)
    if spec.true_track_limit is not None:
        meta["true_track_limit"] = spec.true_track_limit
    return meta


@dataclass
class _Loop:
    """One call's inputs and its time-major output buffers."""

    plant: Any
    controller: Any
    x0: np.ndarray
    time: np.ndarray
    nsub: int
    physics_step: float
    reference: Reference
    disturbance: Disturbance
    control_limits: tuple[float, float] | None
    track_limit: float | np.ndarray | None
    progress: Callable[[float], None] | None
    state_t: np.ndarray  # (nt, n, nx); run-major (n, nt, nx) for _run_compiled
    signals_t: np.ndarray  # (len(SIGNALS), nt, n); (len(SIGNALS), n, nt) for _run_compiled
    mode_t: np.ndarray  # (nt, n)
    status: list[Status]
    valid: np.ndarray  # (n,)
    delay: np.ndarray | None = None  # (n,) physics steps
    noise: np.ndarray | None = None  # (nt, n, nx) measurement noise


def _run_compiled(loop: _Loop) -> None:
    """The whole closed loop of an analytic plant in compiled chunks of periods, the runs
    split into blocks that ``plant.nthread`` threads step side by side (0: one thread per
    CPU, at most one per 8 runs)."""
    plant, law = loop.plant, loop.controller
    time, nsub, h = loop.time, loop.nsub, loop.physics_step
    nt, n = time.size, loop.x0.shape[0]
    lo, hi = loop.control_limits if loop.control_limits is not None else (-np.inf, np.inf)
    ref = references.table(loop.reference, time)
    # new C-ordered writable arrays: one compiled signature whatever the inputs' layout
    truth = np.asarray(plant.row_params(n, h), dtype=np.float64).T.copy()
    vi = -1 if plant.velocity_index is None else plant.velocity_index
    alive = np.ones(n, dtype=bool)
    # one chunk, unless progress is reported (about 20 times) or the disturbance table
    # of a chunk would pass 2e6 values
    chunk = nt if loop.progress is None else -(-nt // 20)
    chunk = max(1, min(chunk, 2_000_000 // max(1, n * nsub)))
    threads = getattr(plant, "nthread", 0) or min(os.cpu_count() or 1, -(-n // 8))
    edges = np.linspace(0, n, min(threads, n) + 1).astype(int)
    # each block's own carried state: state columns, error integral, held command
    blocks = [
        (int(a), np.asarray(loop.x0[a:b], dtype=np.float64).T.copy(), np.zeros(b - a),
         np.zeros(b - a))
        for a, b in pairwise(edges)
    ]  # fmt: skip

    def run(k0: int, k1: int, dist: np.ndarray, block: tuple) -> None:
        first, xs, z, command = block
        kernels.RUN_CHUNK[plant.kernel]((
            law.model_kind, xs, z, command, k0, k1, first, nsub, h, law.period, ref, dist,
            truth, law.nominal, law.laws, law.relative_degree, law.input_sign,
            plant.output_index, vi, float(lo), float(hi), loop.state_t, loop.signals_t,
            loop.valid, alive,
        ))  # fmt: skip

    pool = ThreadPoolExecutor(len(blocks)) if len(blocks) > 1 else None
    try:
        for k0 in range(0, nt, chunk):
            k1 = min(nt, k0 + chunk)
            dist = disturbances.columns(loop.disturbance, k0 * nsub, h, (k1 - k0) * nsub, n)
            if pool is None:
                run(k0, k1, dist, blocks[0])
            else:
                for job in [pool.submit(run, k0, k1, dist, block) for block in blocks]:
                    job.result()
            if loop.progress is not None:
                loop.progress(k1 / nt)
    finally:
        if pool is not None:
            pool.shutdown()
    for i in np.flatnonzero(~alive):
        loop.status[i] = Status.DIVERGED


class _Delay:
    """Commands in transit: per run, ``delay`` physics steps between command and actuator."""

    def __init__(self, delay: np.ndarray, nsub: int) -> None:
        self.periods, self.steps = np.divmod(delay, nsub)
        self.nsub = nsub
        self.ring = np.zeros((int(self.periods.max()) + 2, delay.size))
        self.rows = np.arange(delay.size)
        self.split = bool(self.steps.any())
        self.sub = np.arange(nsub)[None, :] >= self.steps[:, None]  # (n, nsub): new command

    def push(self, k: int, command: np.ndarray) -> np.ndarray:
        """Store period ``k``'s command; the actuator's input over period ``k``: ``(n,)``,
        or ``(n, nsub)`` where a delay splits the period."""
        size = self.ring.shape[0]
        self.ring[k % size] = command
        now = self.ring[(k - self.periods) % size, self.rows]
        now = np.where(k - self.periods >= 0, now, 0.0)
        if not self.split:
            return now
        before = self.ring[(k - self.periods - 1) % size, self.rows]
        before = np.where(k - self.periods - 1 >= 0, before, 0.0)
        return np.where(self.sub, now[:, None], before[:, None])


def _run_python(loop: _Loop) -> None:
    """The closed loop period by period: the law in Python (or one compiled call), the
    plant in one call per period."""
    plant, controller, x0, time = loop.plant, loop.controller, loop.x0, loop.time
    nsub, physics_step, reference = loop.nsub, loop.physics_step, loop.reference
    disturbance, control_limits, track_limit = (
        loop.disturbance,
        loop.control_limits,
        loop.track_limit,
    )
    progress, state_t, mode_t, status, valid = (
        loop.progress,
        loop.state_t,
        loop.mode_t,
        loop.status,
        loop.valid,
    )
    signals_t = loop.signals_t
    nt, (n, _nx) = time.size, x0.shape
    stepper = plant.start(x0, physics_step)
    vi = plant.velocity_index
    rec_t = {name: signals_t[j] for j, name in enumerate(SIGNALS)}
    alive = np.ones(n, dtype=bool)
    everyone = True
    x = x0.copy()
    cstate = controller.init(n)
    limited = control_limits is not None
    lo, hi = control_limits if limited else (-np.inf, np.inf)
    report_every = max(1, nt // 20)
    zeros = np.zeros(n)
    full_state = bool(controller.needs_plant_state)
    chunk = max(1, min(nt, 20_000 // nsub))
    dchunk = np.empty((n, 0, nsub))
    dperiod = np.empty((n, 0))
    delayed = None if loop.delay is None or not loop.delay.any() else _Delay(loop.delay, nsub)
    ref_table = [tuple(row) for row in references.table(reference, time).tolist()]

    def end(runs: np.ndarray, k: int, why: Status) -> None:
        for i in np.flatnonzero(runs):
            status[i] = why
            valid[i] = k
        alive[runs] = False

    for k in range(nt):
        if k % chunk == 0:
            steps = min(chunk, nt - k) * nsub
            dchunk = disturbance.means(k * nsub, physics_step, steps, n).reshape(n, -1, nsub)
            dperiod = dchunk.mean(axis=2)
        dmeans = dchunk[:, k % chunk]
        t = time[k]
        xm = x if loop.noise is None else x + loop.noise[k]  # what the controller reads
        ym = plant.output(xm)
        y = ym if loop.noise is None else plant.output(x)
        y_dot = xm[:, vi] if vi is not None else zeros
        ref = ref_table[k]
        if full_state:
            out, cstate = controller.step(cstate, t, ym, y_dot, ref, plant_state=xm)
        else:
            out, cstate = controller.step(cstate, t, ym, y_dot, ref)
        applied = np.clip(out.u, lo, hi) if limited else out.u
        actuated = applied if delayed is None else delayed.push(k, applied)

        state_t[k] = x
        rec_t["output"][k] = y
        rec_t["reference"][k] = ref[0]
        rec_t["error"][k] = ref[0] - y
        rec_t["sliding"][k] = out.s
        rec_t["control"][k] = out.u
        rec_t["control_eq"][k] = out.u_eq
        rec_t["control_sw"][k] = out.u_sw
        rec_t["applied"][k] = applied
        rec_t["disturbance"][k] = dperiod[:, k % chunk]
        rec_t["error_rate"][k] = ref[1] - y_dot if vi is not None else np.nan
        if out.mode is not None:
            mode_t[k] = out.mode
        bad_u = ~(np.abs(applied) < RUNAWAY)
        if bad_u.any():
            end(bad_u & alive, k + 1, Status.DIVERGED)
            everyone = bool(alive.all())
        if not everyone and not alive.any():
            break
        if everyone:
            x, failed = stepper.advance(None, x, actuated, dmeans, k * nsub)
        else:
            ids = np.flatnonzero(alive)
            x_new, failed_sub = stepper.advance(ids, x[ids], actuated[ids], dmeans[ids], k * nsub)
            x = x.copy()
            x[ids] = x_new
            failed = np.zeros(n, dtype=bool)
            failed[ids] = failed_sub
        runaway = failed
        if not np.abs(x).max() < RUNAWAY:  # one reduction in the common case
            runaway = failed | ~(np.abs(x) < RUNAWAY).all(axis=1)
        if track_limit is not None:
            off = np.abs(x[:, 0]) >= track_limit - TRACK_MARGIN_M
            if off.any():
                end(off & alive & ~runaway, k + 1, Status.LEFT_TRACK)
                everyone = bool(alive.all())
        if runaway.any():
            end(runaway & alive, k + 1, Status.DIVERGED)
            everyone = bool(alive.all())
        if progress is not None and (k + 1) % report_every == 0:
            progress((k + 1) / nt)
