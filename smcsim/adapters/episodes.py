"""Episodes: ``n`` runs of a scenario stepped one control period at a time by commands
from outside (an agent), each run restarted on its own with a plant of its own.

The engine (:func:`smcsim.simulate`) runs whole closed loops; an environment needs the
loop opened at the controller. :class:`Episodes` does each period what the engine's
Python loop does (the command clipped to the controller's limits, held back by the
run's delay, the disturbance over the period, one call of the plant's stepper for all
live runs: MuJoCo's batch or the compiled analytic step, the track and runaway checks)
with the same stepper, so a recorded command sequence replays a run of ``smcsim run``.
Unlike the engine, each run keeps its own clock: :meth:`Episodes.restart` starts any
runs afresh with new values of the varied parameters (a new draw of the true plant,
initial state, delay, sensor noise) while the others go on.

Each run's trace is kept for its current episode (``(n, nt, ...)``; the engine's trace
limit applies), so that :meth:`Episodes.result` gives it as a :class:`SimResult` for
:func:`smcsim.scenario_metrics`, the success criterion and Rerun.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from smcsim import scenarios as sc
from smcsim.result import SimResult, Status
from smcsim.sim.disturbances import means_at
from smcsim.sim.engine import RUNAWAY, check_trace_size
from smcsim.sim.loops import Delay
from smcsim.sim.references import table

__all__ = ["DIVERGED", "ENDED", "LEFT_TRACK", "PLANT_ONLY", "RUNNING", "TIME_UP", "Episodes"]

# a run's state (Episodes.state): going on, terminated (and why), or truncated
RUNNING, LEFT_TRACK, DIVERGED, TIME_UP = 0, 1, 2, 3
ENDED = {LEFT_TRACK: Status.LEFT_TRACK, DIVERGED: Status.DIVERGED}
PLANT_ONLY = "pid"  # the controller sc.build makes beside the spec (never stepped)


class Episodes:
    """``n`` runs of ``config``; ``varied``: the parameters each run may take its own
    value of at :meth:`restart` (batchable scenario parameters, e.g. ``true_pole_mass``),
    each with the range ``(low, high)`` its values must lie in (checked here, ends
    included, by every check a build runs); ``capacity``: the most whole periods of delay
    any run may be given."""

    def __init__(
        self,
        config: sc.ScenarioConfig,
        n: int,
        varied: Mapping[str, tuple[float, float]] | None = None,
        *,
        capacity: int = 0,
    ) -> None:
        sc.check_config(config)
        schema = config.scenario.schema()
        varied = dict(varied or {})
        for key in varied:
            if key not in schema or not schema[key].batchable:
                allowed = sorted(k for k, p in schema.items() if p.batchable)
                raise ValueError(
                    f"{key!r} cannot vary per run; batchable keys: {', '.join(allowed)}"
                )
        self.bounds = {k: (float(lo), float(hi)) for k, (lo, hi) in varied.items()}
        if varied:  # the ends pass every check, the simulator's included
            ends = {k: np.array(b) for k, b in self.bounds.items()}
            sc.build(config, PLANT_ONLY, n=2, batch=ends)
        self.config, self.n, self.varied = config, int(n), tuple(varied)
        self.values = {k: np.full(self.n, float(config[k])) for k in self.varied}
        spec = self._build()
        self.spec = spec
        self.nt, self.nsub, self.period = spec.nt, spec.nsub, spec.control_period
        self.stepper = spec.plant.start(spec.x0, spec.physics_step)
        nx = spec.x0.shape[1]
        check_trace_size(self.n, self.nt, nx)
        self.x = spec.x0.copy()
        self.clock = np.zeros(self.n, dtype=np.int64)
        self.state = np.full(self.n, TIME_UP, dtype=np.int8)  # not started
        periods = int(np.max(spec.delay, initial=0)) // self.nsub if spec.delay is not None else 0
        self.delay = Delay(np.zeros(self.n, dtype=np.int64), self.nsub, max(capacity, periods))
        noisy = spec.sensor_noise is not None or any(k.startswith("noise_") for k in varied)
        self.noise = np.zeros((self.n, self.nt, nx)) if noisy else None
        self.disturbance = spec.disturbance
        self.track = _end_of_track(spec, self.n)
        self.trace = {
            "state": np.full((self.n, self.nt, nx), np.nan),
            **{k: np.full((self.n, self.nt), np.nan) for k in _SIGNALS},
        }

    # ------------------------------------------------------------------ building
    def _build(self, ids: np.ndarray | None = None):
        """The spec of runs ``ids`` (``None``: all) with their values."""
        rows = slice(None) if ids is None else ids
        n = self.n if ids is None else len(ids)
        batch = {k: v[rows].copy() for k, v in self.values.items()}
        # the draws lie in a parsed envelope, whose ends the simulator's checks passed
        return sc.build(self.config, PLANT_ONLY, n=n, batch=batch, drawn=True).spec

    def restart(
        self,
        ids: np.ndarray,
        values: Mapping[str, np.ndarray] | None = None,
        rngs: Sequence[np.random.Generator] | None = None,
    ) -> None:
        """Start runs ``ids`` afresh at time 0: with ``values`` ``{varied key: (m,)}`` (the
        others keep theirs), their sensor noise drawn from ``rngs`` (one generator each).
        Only these runs' spec is built; the others go on untouched."""
        ids = np.asarray(ids, dtype=np.int64)
        for key, value in (values or {}).items():
            if key not in self.values:
                raise ValueError(f"{key!r} is not one of the varied parameters {self.varied}")
            low, high = self.bounds[key]
            value = np.asarray(value, dtype=np.float64)
            if not np.all((value >= low) & (value <= high)):
                raise ValueError(f"{key} must lie in [{low:g}, {high:g}], got {value.tolist()}")
            self.values[key][ids] = value
        spec = self._build(ids)
        base = self.spec
        if spec.reference != base.reference or spec.control_limits != base.control_limits:
            raise ValueError(
                f"{', '.join(self.varied)}: a varied parameter changes the reference or the "
                "actuator limits, which an environment holds for all its runs"
            )
        self.stepper.reconfigure(ids, spec.plant)
        self.stepper.place(ids, spec.x0)
        self.x[ids] = spec.x0
        self.delay.restart(ids, np.zeros(ids.size, np.int64) if spec.delay is None else spec.delay)
        self.track[ids] = _end_of_track(spec, ids.size)
        if any(k in self.varied for k in _PER_RUN_DISTURBANCE):
            batch = {k: self.values[k] for k in _PER_RUN_DISTURBANCE if k in self.values}
            self.disturbance = sc.disturbance_of(self.config.values, batch, self.n)
        if self.noise is not None:
            nx = self.x.shape[1]
            std = np.zeros((ids.size, nx))
            if spec.sensor_noise is not None:
                std = np.broadcast_to(spec.sensor_noise.std, (ids.size, nx))
            generators = rngs if rngs is not None else [np.random.default_rng(0)] * ids.size
            for j, i in enumerate(ids):
                self.noise[i] = generators[j].standard_normal(self.noise.shape[1:]) * std[j]
        self.clock[ids] = 0
        self.state[ids] = RUNNING
        for arr in self.trace.values():
            arr[ids] = np.nan

    # ------------------------------------------------------------------ stepping
    @property
    def time(self) -> np.ndarray:
        """Each run's time in its episode (s), ``(n,)``."""
        return self.clock * self.period

    def measure(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What a controller reads now: the measured states ``(n, nx)`` (the sensor noise
        added), their output ``(n,)`` and output rate ``(n,)`` (0 where the plant has
        none), and the reference ``(n, 3)`` at each run's time."""
        plant = self.spec.plant
        xm = self.x
        if self.noise is not None:
            k = np.minimum(self.clock, self.nt - 1)
            xm = self.x + self.noise[np.arange(self.n), k]
        vi = plant.velocity_index
        rate = xm[:, vi] if vi is not None else np.zeros(self.n)
        return xm, plant.output(xm), rate, table(self.spec.reference, self.time)

    def step(self, command: np.ndarray, hold: np.ndarray | None = None) -> np.ndarray:
        """One control period of every running run with ``command`` ``(n,)`` (in the
        controller's units; the other runs' entries are ignored), except the runs of the
        mask ``hold``, which wait; returns each run's state after it: :data:`RUNNING`, a
        key of :data:`ENDED` or :data:`TIME_UP`.

        The period's sample (the state before the step, the command, what the actuator
        received) joins the run's trace, as in the engine's loop: a run that ends in this
        period keeps it."""
        live = self.state == RUNNING
        if hold is not None:
            live = live & ~hold
        if not live.any():
            return self.state.copy()
        spec, k = self.spec, self.clock.copy()
        command = np.asarray(command, dtype=np.float64).reshape(self.n)
        limits = spec.control_limits
        applied = np.clip(command, *limits) if limits is not None else command
        actuated = self.delay.push(k, applied)
        d = means_at(self.disturbance, k * self.nsub, spec.physics_step, self.nsub)
        self._record(np.flatnonzero(live), k, command, actuated, d)
        self._end(live & ~(np.abs(applied) < RUNAWAY), DIVERGED)
        ids = np.flatnonzero(live & (self.state == RUNNING))
        if ids.size:
            sel = None if ids.size == self.n else ids
            x_new, failed = self.stepper.advance(
                sel, self.x[ids], actuated[ids], d[ids], k[ids] * self.nsub
            )
            self.x[ids] = x_new
            runaway = np.zeros(self.n, dtype=bool)
            runaway[ids] = failed | ~(np.abs(x_new) < RUNAWAY).all(axis=1)
            off = np.zeros(self.n, dtype=bool)
            off[ids] = np.abs(x_new[:, 0]) >= self.track[ids] - spec.track_margin
            self._end(off & ~runaway, LEFT_TRACK)
            self._end(runaway, DIVERGED)
        self.clock[live] += 1
        self.state[live & (self.state == RUNNING) & (self.clock >= self.nt)] = TIME_UP
        return self.state.copy()

    def _record(
        self, rows: np.ndarray, k: np.ndarray, command: np.ndarray, actuated: np.ndarray, d
    ) -> None:
        """Sample ``k`` of runs ``rows``, as the engine records one: the true state, output
        and error; the error's rate from the measured rate, as the controller read it."""
        plant, trace = self.spec.plant, self.trace
        kk = k[rows]
        x = self.x[rows]
        y = plant.output(x)
        ref = table(self.spec.reference, kk * self.period)
        trace["state"][rows, kk] = x
        trace["output"][rows, kk] = y
        trace["reference"][rows, kk] = ref[:, 0]
        trace["error"][rows, kk] = ref[:, 0] - y
        vi = plant.velocity_index
        if vi is not None:
            rate = x[:, vi] if self.noise is None else x[:, vi] + self.noise[rows, kk, vi]
            trace["error_rate"][rows, kk] = ref[:, 1] - rate
        trace["control"][rows, kk] = command[rows]
        received = actuated if actuated.ndim == 1 else actuated.mean(axis=1)
        trace["applied"][rows, kk] = received[rows]
        trace["disturbance"][rows, kk] = d[rows].mean(axis=1)

    def _end(self, runs: np.ndarray, why: int) -> None:
        self.state[runs & (self.state == RUNNING)] = why

    # ------------------------------------------------------------------ results
    def valid(self, i: int) -> int:
        """Samples of run ``i``'s current episode so far."""
        return int(min(self.clock[i], self.nt))

    def result(self, i: int) -> SimResult:
        """Run ``i``'s current episode as a one-run :class:`SimResult` (its samples so far,
        NaN after), with the run's status."""
        spec = self.spec
        why = ENDED.get(int(self.state[i]), Status.OK)
        trace = {k: v[i : i + 1].copy() for k, v in self.trace.items()}
        nan = np.full((1, self.nt), np.nan)
        meta = dict(spec.meta)
        if np.isfinite(self.track[i]):
            meta["true_track_limit"] = self.track[i : i + 1].copy()
        return SimResult(
            time=np.arange(self.nt) * self.period,
            state=trace["state"],
            output=trace["output"],
            reference=trace["reference"],
            error=trace["error"],
            sliding=nan,
            control=trace["control"],
            control_eq=trace["control"].copy(),
            control_sw=np.zeros((1, self.nt)),
            applied=trace["applied"],
            disturbance=trace["disturbance"],
            error_rate=trace["error_rate"],
            mode=np.zeros((1, self.nt), np.int8),
            status=(why,),
            valid_samples=np.array([self.valid(i)]),
            control_period=self.period,
            physics_step=spec.physics_step,
            state_names=tuple(spec.plant.state_names),
            boundary_layer=np.array([np.nan]),
            control_limits=spec.control_limits,
            track_limit=spec.track_limit,
            output_units=spec.output_units,
            control_units=spec.control_units,
            meta=meta,
        )

    def drawn(self, i: int) -> dict[str, float]:
        """Run ``i``'s values of the varied parameters."""
        return {k: _plain(v[i]) for k, v in self.values.items()}


_PER_RUN_DISTURBANCE = ("dist_amp", "dist_omega")  # what the N runs' disturbance takes per run
_SIGNALS = (
    "output",
    "reference",
    "error",
    "error_rate",
    "control",
    "applied",
    "disturbance",
)


def _end_of_track(spec, n: int) -> np.ndarray:
    """Where each of the spec's ``n`` runs leaves its track (m; inf: no track)."""
    end = spec.end_of_track
    return np.broadcast_to(np.inf if end is None else end, (n,)).astype(float)


def _plain(value: float) -> float | int:
    value = float(value)
    return int(value) if math.isfinite(value) and value == int(value) else value
