"""The batched closed-loop engine: one call simulates ``n`` runs, batch axis first.

Each control period: the controller (vectorised over the batch) computes ``u`` from the
sampled state, the actuator clips it, and the plant advances ``n_substeps`` physics steps
with ``u`` held (zero-order hold). MuJoCo plants step in one ``Batch.rollout`` call per
period; analytic plants in one compiled fixed-step RK4 call, or, with a library law, the
whole closed loop compiled, blocks of runs on ``plant.nthread`` threads (results do not
depend on the thread count). A run that diverges or leaves its track is marked, keeps its
data up to that point (NaN after) and is no longer stepped; the others go on. A caller's
stop rule (:class:`smcsim.sim.loops.StopRule`) may end runs early in the same way (status
``stopped``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from smcsim import kernels
from smcsim._validate import check_callable, check_kind, check_range, substeps
from smcsim.control.controllers import ControllerState, ControlOutput
from smcsim.kernels.sums import start_sums
from smcsim.plants import mjlog
from smcsim.result import SIGNALS, SimResult, Status
from smcsim.sim import fused
from smcsim.sim.loops import (
    Loop,
    SizedStopRule,
    StopRule,
    SumStopRule,
    run_compiled,
    run_python,
)
from smcsim.sim.spec import SimSpec
from smcsim.sim.sums import RunSums, SumWindows, finish, from_trace

__all__ = [
    "MAX_TRACE_BYTES",
    "RUNAWAY",
    "Controller",
    "StopRule",
    "check_trace_size",
    "compiles_whole_loop",
    "simulate",
    "simulate_sums",
    "substeps",
]

RUNAWAY = kernels.RUNAWAY  # a state or control beyond this magnitude counts as diverged
MAX_TRACE_BYTES = 4 * 2**30  # recorded trace of one call


def check_trace_size(n: int, nt: int, nx: int) -> None:
    """``ValueError`` where ``n`` runs of ``nt`` control periods with ``nx`` states would
    record more than :data:`MAX_TRACE_BYTES` of trace in one :func:`simulate` call."""
    trace_bytes = 8 * n * nt * (nx + len(SIGNALS) + 1)  # states, signals, mode
    if trace_bytes > MAX_TRACE_BYTES:
        raise ValueError(
            f"{n} runs of {nt} control periods need {trace_bytes / 2**30:.1f} GiB of trace; "
            f"shorten duration, lengthen control_period or split the batch "
            f"(limit {MAX_TRACE_BYTES / 2**30:.0f} GiB)"
        )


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
    if period is None or not callable(getattr(controller, "step", None)):
        raise TypeError(
            "controller must be a controller (smcsim.build_controller or smcsim.build), "
            f"with control_period, init and step; got {type(controller).__name__}"
        )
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
    stop: StopRule | None = None,
) -> SimResult:
    """Simulate the ``spec.n`` closed-loop runs of ``spec`` for ``spec.duration`` s.

    The controller must have been built for ``spec.control_period`` (``ValueError``
    naming both otherwise). ``control_limits`` clips the command; ``track_limit`` marks a
    cart-pole run ``left_track`` once ``|x|`` comes within ``spec.track_margin`` of it.
    ``progress`` is called with the fraction done, about 20 times. ``compiled``: compute a
    library law (any reaching law, or the PID) or the swing-up controller over one in one
    compiled call per period, and run an analytic plant's whole closed loop compiled
    (:mod:`smcsim.sim.fused`); ``None`` does so
    where supported, ``True`` insists (``ValueError`` for other controllers), ``False``
    keeps every step in Python/numpy. ``stop`` (:class:`StopRule`) ends runs early: they
    keep their samples up to there, with status ``stopped``.
    """
    loop, whole_loop, controller = _prepare(spec, controller, progress, compiled, stop, None)
    with mjlog.capture() as messages:
        (run_compiled if whole_loop else run_python)(loop)
    return _traced(spec, controller, loop, whole_loop, mjlog.summarize(messages))


def simulate_sums(
    spec: SimSpec,
    controller: Controller,
    *,
    late: float = 0.0,
    window: tuple[float, float] | None = None,
    final: float | None = None,
    progress: Callable[[float], None] | None = None,
    compiled: bool | None = None,
    stop: StopRule | SumStopRule | None = None,
) -> RunSums:
    """:func:`simulate`, keeping of each run only the sums a cost reads
    (:class:`smcsim.sim.sums.RunSums`): the steady TV from ``late`` s, the error's peak to
    peak over ``window`` ``(start, end)`` s, a swing-up's criteria over its last ``final``
    s (``None``: none; :func:`smcsim.sim.sums.swingup_outcome`). Where the whole closed
    loop runs compiled, the loop adds them up as it goes and no trace is kept (no trace
    limit; ``stop`` must be a :class:`SumStopRule`, and is told the sums so far); elsewhere
    they come from the trace
    (:func:`smcsim.sim.sums.from_trace`), and ``stop`` is a :class:`StopRule`."""
    check_range(late, "late", low=0.0)
    if window is not None:
        if not (isinstance(window, tuple) and len(window) == 2):
            raise ValueError(f"window must be (start, end) in s or None, got {window!r}")
        check_range(window[0], "window start", low=0.0)
        check_range(window[1], "window end", low=window[0])
    if final is not None:
        check_range(final, "final", low=0.0, low_open=True)
    windows = SumWindows.of(np.arange(spec.nt) * spec.control_period, late, window, final)
    loop, whole_loop, controller = _prepare(spec, controller, progress, compiled, stop, windows)
    with mjlog.capture() as messages:
        (run_compiled if whole_loop else run_python)(loop)
    warnings = mjlog.summarize(messages)
    boundary = loop.boundary_layer
    if whole_loop:
        raw = loop.sums
    else:
        result = _traced(spec, controller, loop, whole_loop, warnings)
        names = result.state_names
        cart = result.state_of("cart_position_m") if "cart_position_m" in names else None
        angle = result.state_of("theta_rad") if "theta_rad" in names else None
        raw = from_trace(
            result.error,
            result.applied,
            result.sliding,
            cart,
            loop.valid,
            boundary,
            windows,
            angle,
        )
    track = spec.end_of_track
    return RunSums(
        status=tuple(loop.status),
        valid_samples=loop.valid,
        nt=spec.nt,
        control_period=spec.control_period,
        boundary_layer=boundary,
        track_limit=None if track is None else np.broadcast_to(track, (spec.n,)).astype(float),
        final_window=None if final is None else float(final),
        output_units=spec.output_units,
        control_units=spec.control_units,
        warnings=warnings,
        **finish(raw, spec.control_period, spec.nt, loop.valid),
    )


def compiles_whole_loop(
    spec: SimSpec, controller: Controller, compiled: bool | None = None
) -> bool:
    """Whether :func:`simulate` runs this closed loop as one compiled call (then
    :func:`simulate_sums` keeps no trace)."""
    if not isinstance(spec, SimSpec):
        raise TypeError(f"spec must be a SimSpec, got {type(spec).__name__}")
    _check_controller(spec, controller)
    return _loop_form(spec, controller, compiled)[1]


def _loop_form(
    spec: SimSpec, controller: Controller, compiled: bool | None
) -> tuple[bool, bool, Controller]:
    """Whether the law runs compiled, whether the whole loop does, and the controller as
    it runs (the swing-up wrapped for its compiled step)."""
    if compiled is not None:
        check_kind(compiled, "compiled", bool, "True, False or None")
    law_compiled = compiled is not False and fused.compilable(controller)
    swinging = compiled is not False and fused.swingup_compilable(controller)
    in_loop = compiled is not False and fused.loop_compilable(controller)
    if swinging:
        controller = fused.CompiledSwingUp(controller, spec.n)  # one compiled call a period
    whole_loop = (
        (law_compiled or swinging or in_loop)
        and (spec.track_limit is None or spec.plant.kernel == kernels.CARTPOLE)
        and (spec.delay is None or not (np.asarray(spec.delay) % spec.nsub).any())
        and fused.supported(spec.plant, controller)
    )
    if compiled and not (law_compiled or swinging or (in_loop and whole_loop)):
        raise ValueError("this controller has no compiled form")
    # the full-state LQR runs compiled inside the whole loop alone
    return law_compiled or (in_loop and whole_loop), whole_loop, controller


def _prepare(
    spec: SimSpec,
    controller: Controller,
    progress: Callable[[float], None] | None,
    compiled: bool | None,
    stop: StopRule | SumStopRule | None,
    windows: SumWindows | None,
) -> tuple[Loop, bool, Controller]:
    """The checked inputs of one call: its :class:`Loop` (the trace allocated unless the
    whole loop runs compiled with ``windows``: sums then), whether the whole loop runs
    compiled, and the controller as built (the swing-up wrapped for its compiled step)."""
    if not isinstance(spec, SimSpec):
        raise TypeError(f"spec must be a SimSpec, got {type(spec).__name__}")
    _check_controller(spec, controller)
    if progress is not None:
        check_callable(progress, "progress")
    plant, x0 = spec.plant, spec.x0
    nt, control_period, physics_step = spec.nt, spec.control_period, spec.physics_step
    n, nx = x0.shape
    if isinstance(stop, SizedStopRule) and stop.runs != n:
        raise ValueError(f"the stop rule covers {stop.runs} runs; the simulation has {n}")
    law_compiled, whole_loop, controller = _loop_form(spec, controller, compiled)
    summed = whole_loop and windows is not None
    if stop is not None:
        needs = SumStopRule if summed else StopRule
        if not isinstance(stop, needs):
            what = "runs without a trace (on_sums)" if summed else "traced runs (a callable)"
            raise TypeError(f"stop must be a stop rule of {what}, got {type(stop).__name__}")
    if not summed:
        check_trace_size(n, nt, nx)
    spec.disturbance.reset(n)
    # the compiled loop writes each run's samples contiguously (run-major), the Python
    # loop all runs of a period at once (time-major), transposed after; a summed run
    # writes no trace
    if summed:
        state_t, signals_t = np.empty((1, 1, nx)), np.empty((len(SIGNALS), 1, 1))
        mode_t = np.zeros((1, 1), dtype=np.int8)
    elif whole_loop:
        state_t = np.empty((n, nt, nx))
        signals_t = np.empty((len(SIGNALS), n, nt))
        mode_t = np.zeros((n, nt), dtype=np.int8)
    else:
        state_t = np.empty((nt, n, nx))
        signals_t = np.empty((len(SIGNALS), nt, n))
        mode_t = np.zeros((nt, n), dtype=np.int8)
    boundary = np.broadcast_to(np.asarray(controller.boundary_layer, dtype=np.float64), (n,)).copy()
    loop = Loop(
        plant=plant,
        controller=fused.CompiledController(controller, n) if law_compiled else controller,
        x0=x0,
        time=np.arange(nt) * control_period,
        nsub=spec.nsub,
        physics_step=physics_step,
        reference=spec.reference,
        disturbance=spec.disturbance,
        control_limits=spec.control_limits,
        track_limit=spec.end_of_track,
        progress=progress,
        stop=stop,
        track_margin=spec.track_margin,
        state_t=state_t,
        signals_t=signals_t,
        mode_t=mode_t,
        status=[Status.OK] * n,
        valid=np.full(n, nt, dtype=np.int64),
        delay=spec.delay,
        noise=None if spec.sensor_noise is None else spec.sensor_noise.draw(nt, n),
        sums=start_sums(n) if summed else None,
        windows=windows,
        boundary_layer=boundary,
    )
    return loop, whole_loop, controller


def _traced(
    spec: SimSpec, controller: Controller, loop: Loop, whole_loop: bool, warnings: tuple[str, ...]
) -> SimResult:
    """The :class:`SimResult` of a traced call that has run."""
    nt, valid = spec.nt, loop.valid
    state_t, signals_t, mode_t = loop.state_t, loop.signals_t, loop.mode_t
    # runs that ended early keep their samples up to the end, NaN after (starting the
    # buffers as NaN instead cost a 1200 s tank batch 10 - 15 % more: its runs go on)
    for i in np.flatnonzero(valid < nt):
        end = valid[i]
        if whole_loop:  # (its modes past the end stay 0)
            state_t[i, end:] = np.nan
            signals_t[:, i, end:] = np.nan
        else:
            state_t[end:, i] = np.nan
            signals_t[:, end:, i] = np.nan
            mode_t[end:, i] = 0
    if whole_loop:
        state, rec = state_t, {name: signals_t[j] for j, name in enumerate(SIGNALS)}
    else:
        state = np.ascontiguousarray(state_t.transpose(1, 0, 2))
        rec = {name: np.ascontiguousarray(signals_t[j].T) for j, name in enumerate(SIGNALS)}
    mode = mode_t if whole_loop else np.ascontiguousarray(mode_t.T)
    return SimResult(
        time=loop.time,
        state=state,
        mode=mode,
        status=tuple(loop.status),
        valid_samples=valid,
        control_period=spec.control_period,
        physics_step=spec.physics_step,
        state_names=tuple(spec.plant.state_names),
        boundary_layer=loop.boundary_layer,
        control_limits=spec.control_limits,
        track_limit=spec.track_limit,
        output_units=spec.output_units,
        control_units=spec.control_units,
        mode_names=tuple(controller.mode_names),
        meta=_result_meta(spec),
        warnings=warnings,
        **rec,
    )


def _result_meta(spec: SimSpec) -> dict[str, Any]:
    """The spec's meta, and ``true_track_limit`` (m, per run) where the physical track
    differs from the controller's."""
    meta = dict(spec.meta)
    if spec.true_track_limit is not None:
        meta["true_track_limit"] = spec.true_track_limit
    return meta
