"""The closed loop itself, in its two forms: period by period in Python (any plant and
controller), and an analytic plant's whole loop compiled, blocks of runs on threads.

:func:`smcsim.sim.engine.simulate` checks its inputs, allocates the trace and picks the form.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from smcsim import kernels
from smcsim.result import SIGNALS, Status
from smcsim.sim import disturbances, fused, references
from smcsim.sim.disturbances import Disturbance
from smcsim.sim.references import Reference
from smcsim.sim.sums import SumWindows, finish
from smcsim.threads import blocks as thread_blocks
from smcsim.threads import run_blocks

__all__ = [
    "Delay",
    "Loop",
    "SizedStopRule",
    "StopRule",
    "SumStopRule",
    "run_compiled",
    "run_python",
]

RUNAWAY = kernels.RUNAWAY
MAX_DIST_VALUES = 2_000_000  # the most disturbance sub-step means drawn at once


@runtime_checkable
class StopRule(Protocol):
    """Ends runs early. ``rule(k0, k1, signals, alive)`` sees the samples ``k0:k1`` of every
    run, ``{name: (n, k1 - k0)}`` for each name of ``SIGNALS`` (a run that already ended
    holds meaningless values there), and ``alive`` ``(n,)``, the runs still going; it
    returns a ``(n,)`` bool mask of the runs to stop after sample ``k1 - 1``. Called every
    ``max(1, nt // 100)`` periods in the Python loop, every ``max(1, nt // 20)`` in the
    compiled one."""

    def __call__(
        self, k0: int, k1: int, signals: Mapping[str, np.ndarray], alive: np.ndarray, /
    ) -> np.ndarray: ...


@runtime_checkable
class SumStopRule(Protocol):
    """A stop rule of runs that keep no trace (:func:`smcsim.sim.engine.simulate_sums`):
    ``rule.on_sums(k1, sums, alive)`` sees each run's terms of
    :class:`smcsim.sim.sums.RunSums` over its samples before ``k1``, ``{name: (n,)}``, and
    returns the runs to stop after sample ``k1 - 1``, as :class:`StopRule`."""

    def on_sums(
        self, k1: int, sums: Mapping[str, np.ndarray], alive: np.ndarray, /
    ) -> np.ndarray: ...


@runtime_checkable
class SizedStopRule(StopRule, Protocol):
    """A stop rule made for ``runs`` runs, which the engine checks before any work."""

    runs: int


@dataclass
class Loop:
    """One call's inputs and its output buffers (time-major, or run-major for
    :func:`run_compiled`)."""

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
    stop: StopRule | None
    state_t: np.ndarray  # (nt, n, nx); run-major (n, nt, nx) for run_compiled
    signals_t: np.ndarray  # (len(SIGNALS), nt, n); (len(SIGNALS), n, nt) for run_compiled
    mode_t: np.ndarray  # (nt, n)
    status: list[Status]
    valid: np.ndarray  # (n,)
    delay: np.ndarray | None = None  # (n,) physics steps
    noise: np.ndarray | None = None  # (nt, n, nx) measurement noise
    track_margin: float = 0.0  # m: a run is off its track this close to the end
    # a run without a trace (run_compiled only): its raw sums (n, len(SUM_COLUMNS)), which
    # samples their windowed terms read, and each run's boundary layer (n,)
    sums: np.ndarray | None = None
    windows: SumWindows | None = None
    boundary_layer: np.ndarray | None = None


def run_compiled(loop: Loop) -> None:
    """The whole closed loop of an analytic plant in compiled chunks of periods, the runs
    split into blocks that ``plant.nthread`` threads step side by side (0: see
    :func:`default_threads`)."""
    plant, law = loop.plant, loop.controller
    time, nsub, h = loop.time, loop.nsub, loop.physics_step
    nt, n = time.size, loop.x0.shape[0]
    trace = loop.sums is None
    sums = np.zeros((1, 1)) if trace else loop.sums
    windows = loop.windows or SumWindows()
    phi = np.zeros(1) if trace else np.asarray(loop.boundary_layer, dtype=np.float64)
    noisy = loop.noise is not None
    nx = loop.x0.shape[1]
    noise = np.zeros((1, 1, nx)) if not noisy else np.ascontiguousarray(loop.noise, dtype=float)
    lo, hi = loop.control_limits if loop.control_limits is not None else (-np.inf, np.inf)
    ref = references.table(loop.reference, time)
    truth = np.asarray(plant.row_params(n, h), dtype=np.float64)  # (n, k)
    # the swing-up controller's table and state (a placeholder for a law's loop), the
    # track each run ends at, and which runs left it
    swinging = isinstance(law, fused.CompiledSwingUp)
    sw = law.table if swinging else np.zeros((1, 1))
    swing_state = law.init(n) if swinging else np.zeros((1, 1))
    track = np.broadcast_to(
        np.asarray(np.inf if loop.track_limit is None else loop.track_limit, dtype=np.float64),
        (n,),
    ).copy()
    left = np.zeros(n, dtype=bool)
    # a delay of whole periods per run (the engine runs a split period in Python)
    delay = np.zeros(n, dtype=np.int64)
    if loop.delay is not None:
        delay = np.broadcast_to(np.asarray(loop.delay).astype(np.int64) // nsub, (n,)).copy()
    ring = np.zeros((n, int(delay.max()) + 2 if delay.any() else 1))
    vi = -1 if plant.velocity_index is None else plant.velocity_index
    alive = np.ones(n, dtype=bool)
    rule = loop.stop
    # one window, unless progress is reported or a stop rule applied (about 20 times, at
    # the same samples whatever the number of runs); a window runs in chunks whose
    # disturbance table stays within MAX_DIST_VALUES
    window = nt if loop.progress is None and rule is None else -(-nt // 20)
    chunk = max(1, min(window, MAX_DIST_VALUES // max(1, n * nsub)))
    threads = default_threads(n, chunk * nsub, getattr(plant, "nthread", 0))
    # each block's own carried slots: its runs' indices and number still going, their
    # state columns, error integrals, super-twisting states, held commands and plant
    # parameters (new C-ordered writable arrays: one compiled signature whatever the
    # inputs' layout)
    blocks = [
        [
            np.arange(a, b, dtype=np.int64),
            int(b - a),
            np.asarray(loop.x0[a:b], dtype=np.float64).T.copy(),
            np.zeros(b - a),
            np.zeros(b - a),
            np.zeros(b - a),
            truth[a:b].T.copy(),
        ]
        for a, b in thread_blocks(n, threads)
    ]

    def run(k0: int, k1: int, dist: np.ndarray, block: list) -> None:
        rows, live, xs, z, w, command, p = block
        args = kernels.ChunkArgs(
            rows=rows,
            live=live,
            xs=xs,
            z=z,
            w=w,
            command=command,
            p=p,
            k_start=k0,
            k_stop=k1,
            nsub=nsub,
            h=h,
            period=law.period,
            ref=ref,
            dist=dist,
            nominal=law.nominal,
            laws=law.laws,
            relative_degree=law.relative_degree,
            input_sign=law.input_sign,
            oi=plant.output_index,
            vi=vi,
            lo=float(lo),
            hi=float(hi),
            state_out=loop.state_t,
            signals=loop.signals_t,
            valid=loop.valid,
            alive=alive,
            swinging=swinging,
            sw=sw,
            swing_state=swing_state,
            mode_out=loop.mode_t,
            wrap=bool(getattr(plant, "wrap_output", False)),
            track=track,
            track_margin=float(loop.track_margin),
            left=left,
            delay=delay,
            ring=ring,
            trace=trace,
            sums=sums,
            late_from=windows.late_from,
            w0=windows.w0,
            w1=windows.w1,
            f0=windows.final_from,
            up=windows.up_angle,
            phi=phi,
            noisy=noisy,
            noise=noise,
        )
        block[1] = kernels.RUN_CHUNK[plant.kernel](args)

    # the whole run's disturbance table at once where it fits (the same sub-step means,
    # one call instead of one per chunk), else chunk by chunk
    whole = None
    if nt * nsub * n <= MAX_DIST_VALUES:
        whole = disturbances.columns(loop.disturbance, 0, h, nt * nsub, n)

    def run_chunk(k0: int, k1: int) -> None:
        going = [block for block in blocks if block[1] > 0]
        if not going:
            return
        if whole is not None:
            dist = whole[k0 * nsub : k1 * nsub]
        else:
            dist = disturbances.columns(loop.disturbance, k0 * nsub, h, (k1 - k0) * nsub, n)
        # the calling thread runs the first block, one pool for the run the others
        run_blocks(
            lambda i, _: run(k0, k1, dist, going[i]),
            [(i, i + 1) for i in range(len(going))],
            workers=len(blocks) - 1,
        )

    for w0 in range(0, nt, window):
        w1 = min(nt, w0 + window)
        for k0 in range(w0, w1, chunk):
            run_chunk(k0, min(w1, k0 + chunk))
        if rule is not None and not trace:
            apply_stop(loop, w0, w1, finish(sums, law.period, nt), alive)
        elif rule is not None:
            # a stopped run leaves its slot when its block's next chunk starts
            signals = {name: loop.signals_t[j][:, w0:w1] for j, name in enumerate(SIGNALS)}
            apply_stop(loop, w0, w1, signals, alive)
        if loop.progress is not None:
            loop.progress(w1 / nt)
    for i in np.flatnonzero(~alive):
        if loop.status[i] == Status.OK:
            loop.status[i] = Status.LEFT_TRACK if left[i] else Status.DIVERGED


# below this many sub-steps of all runs a chunk, one thread: handing blocks to threads
# costs more than it saves (measured on a 50-run Van der Pol tuning call: 20 chunks of
# 5e4 sub-steps ran 0.08 - 0.12 s faster over 99 calls on one thread than on two)
MIN_THREADED_SUBSTEPS = 200_000


def default_threads(n: int, substeps: int, nthread: int = 0) -> int:
    """Threads for ``n`` runs stepped ``substeps`` physics steps a chunk: ``nthread`` if set,
    else one per CPU, at most one per 8 runs, and one for chunks under
    :data:`MIN_THREADED_SUBSTEPS` sub-steps of all runs."""
    if nthread:
        return nthread
    if n * substeps < MIN_THREADED_SUBSTEPS:
        return 1
    return min(os.cpu_count() or 1, -(-n // 8))


def apply_stop(
    loop: Loop, k0: int, k1: int, signals: Mapping[str, np.ndarray], alive: np.ndarray
) -> np.ndarray:
    """Ask the stop rule about samples ``k0:k1`` (``signals``: the runs' sums over their
    samples before ``k1`` where they keep no trace); mark the live runs it stops."""
    rule = loop.stop
    assert rule is not None
    if loop.sums is not None:
        mask = np.asarray(rule.on_sums(k1, signals, alive))
    else:
        mask = np.asarray(rule(k0, k1, signals, alive))
    if mask.shape != alive.shape or mask.dtype != np.bool_:
        raise ValueError(
            f"a stop rule returns one bool per run, shape {alive.shape}; got {mask.dtype} "
            f"{mask.shape}"
        )
    mask = mask & alive
    _end(loop, alive, mask, k1, Status.STOPPED)
    return mask


def _end(loop: Loop, alive: np.ndarray, runs: np.ndarray, k: int, why: Status) -> None:
    """Runs ``runs`` (a mask) end with status ``why``, their first ``k`` samples valid."""
    for i in np.flatnonzero(runs):
        loop.status[i] = why
        loop.valid[i] = k
    alive[runs] = False


class Delay:
    """Commands in transit: per run, ``delay`` physics steps between command and actuator.

    ``capacity``: the most whole periods of delay a run may be given by :meth:`restart`
    (default: the largest of ``delay``). The clock ``k`` of :meth:`push` is one period
    index for all runs, or ``(n,)``, each run's own."""

    def __init__(self, delay: np.ndarray, nsub: int, capacity: int | None = None) -> None:
        self.periods, self.steps = np.divmod(np.asarray(delay, dtype=np.int64), nsub)
        self.nsub = nsub
        most = int(self.periods.max()) if capacity is None else max(capacity, self.periods.max())
        self.ring = np.zeros((most + 2, delay.size))
        self.rows = np.arange(delay.size)
        self._split()

    def _split(self) -> None:
        self.split = bool(self.steps.any())
        self.sub = np.arange(self.nsub)[None, :] >= self.steps[:, None]  # (n, nsub): new command

    def restart(self, rows: np.ndarray, delay: np.ndarray) -> None:
        """Runs ``rows`` start afresh with ``delay`` physics steps: nothing in transit."""
        periods, steps = np.divmod(np.asarray(delay, dtype=np.int64), self.nsub)
        if periods.size and periods.max() > self.ring.shape[0] - 2:
            raise ValueError(
                f"a delay of {int(periods.max())} periods exceeds the line's capacity "
                f"({self.ring.shape[0] - 2})"
            )
        self.periods[rows], self.steps[rows] = periods, steps
        self.ring[:, rows] = 0.0
        self._split()

    def push(self, k: int | np.ndarray, command: np.ndarray) -> np.ndarray:
        """Store period ``k``'s command; the actuator's input over period ``k``: ``(n,)``,
        or ``(n, nsub)`` where a delay splits the period."""
        size = self.ring.shape[0]
        self.ring[k % size, self.rows] = command
        now = self.ring[(k - self.periods) % size, self.rows]
        now = np.where(k - self.periods >= 0, now, 0.0)
        if not self.split:
            return now
        before = self.ring[(k - self.periods - 1) % size, self.rows]
        before = np.where(k - self.periods - 1 >= 0, before, 0.0)
        return np.where(self.sub, now[:, None], before[:, None])


def run_python(loop: Loop) -> None:
    """The closed loop period by period: the law in Python (or one compiled call), the
    plant in one call per period."""
    plant, controller, x0, time = loop.plant, loop.controller, loop.x0, loop.time
    nsub, physics_step, reference = loop.nsub, loop.physics_step, loop.reference
    disturbance, control_limits, track_limit = (
        loop.disturbance,
        loop.control_limits,
        loop.track_limit,
    )
    progress, state_t, mode_t = loop.progress, loop.state_t, loop.mode_t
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
    stop_every = max(1, nt // 100)
    zeros = np.zeros(n)
    full_state = bool(controller.needs_plant_state)
    chunk = max(1, min(nt, 20_000 // nsub))
    dchunk = np.empty((n, 0, nsub))
    dperiod = np.empty((n, 0))
    delayed = None if loop.delay is None or not loop.delay.any() else Delay(loop.delay, nsub)
    ref_table = [tuple(row) for row in references.table(reference, time).tolist()]

    def end(runs: np.ndarray, k: int, why: Status) -> None:
        _end(loop, alive, runs, k, why)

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
        # what the plant receives over the period: the delayed command (0 until the first
        # arrives), its mean where a delay of physics steps splits the period
        rec_t["applied"][k] = actuated if actuated.ndim == 1 else actuated.mean(axis=1)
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
            off = np.abs(x[:, 0]) >= track_limit - loop.track_margin
            if off.any():
                end(off & alive & ~runaway, k + 1, Status.LEFT_TRACK)
                everyone = bool(alive.all())
        if runaway.any():
            end(runaway & alive, k + 1, Status.DIVERGED)
            everyone = bool(alive.all())
        if loop.stop is not None and (k + 1) % stop_every == 0:
            k0 = k + 1 - stop_every
            signals = {name: rec_t[name][k0 : k + 1].T for name in SIGNALS}
            if apply_stop(loop, k0, k + 1, signals, alive).any():
                everyone = bool(alive.all())
        if progress is not None and (k + 1) % report_every == 0:
            progress((k + 1) / nt)
