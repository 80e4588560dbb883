"""The whole closed loop compiled: one function per plant kind (:data:`RUN_CHUNK`), made
from one loop in which the kind is a constant, so a run compiles only its own plant. The
Python loop it mirrors is :func:`smcsim.sim.loops.run_python`; :func:`smcsim.sim.loops.
run_compiled` calls it on threads, a block of runs each.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from smcsim.kernels._cache import jit
from smcsim.kernels.cartpole import cartpole_affine, cartpole_channel, cartpole_step
from smcsim.kernels.laws import law_row, next_cart_integral, next_integral, next_twist, state_lqr
from smcsim.kernels.layout import (
    APPLIED,
    AW_HI,
    AW_LO,
    CARTPOLE,
    CONTROL,
    CONTROL_EQ,
    CONTROL_SW,
    DISTURBANCE,
    ERROR,
    ERROR_RATE,
    IS_STATE_LQR,
    KI,
    LQR_K,
    OUTPUT,
    REFERENCE,
    RUNAWAY,
    SLIDING,
    TANK,
    VDP,
)
from smcsim.kernels.step import advance
from smcsim.kernels.sums import abs_wrapped, add_sample
from smcsim.kernels.swingup import swingup_row
from smcsim.kernels.tank import tank_affine, tank_step
from smcsim.kernels.vdp import vdp_affine, vdp_step

# the arguments of a compiled closed loop (RUN_CHUNK), by name: see run_chunk in
# _closed_loop for what each holds
ChunkArgs = namedtuple(
    "ChunkArgs",
    (
        "rows",
        "live",
        "xs",
        "z",
        "w",
        "command",
        "p",
        "k_start",
        "k_stop",
        "nsub",
        "h",
        "period",
        "ref",
        "dist",
        "nominal",
        "laws",
        "relative_degree",
        "input_sign",
        "oi",
        "vi",
        "lo",
        "hi",
        "state_out",
        "signals",
        "valid",
        "alive",
        # the cart-pole's: the swing-up controller (swinging) with its per-run table, its
        # state and mode trace (n, nt); the output wrapped to (-pi, pi]; the track (per run,
        # inf for none), the margin a run ends at, and which runs left it
        "swinging",
        "sw",
        "swing_state",
        "mode_out",
        "wrap",
        "track",
        "track_margin",
        "left",
        # whole control periods of delay per run, and each run's ring of the commands in
        # transit (n, max delay + 2; one column without a delay)
        "delay",
        "ring",
        # a run without a trace (trace false: state_out, signals and mode_out are not
        # written) adds its samples to its row of sums (smcsim.kernels.sums), with the late
        # part's first sample, the window [w0, w1), the swing-up's final window's first
        # sample f0 and up band (rad), and each run's boundary layer phi
        "trace",
        "sums",
        "late_from",
        "w0",
        "w1",
        "f0",
        "up",
        "phi",
        # sensor noise: whether there is any, and each period's (nt, n, nx) added to the
        # state the controller reads (one (1, 1, nx) placeholder without)
        "noisy",
        "noise",
    ),
)


def _closed_loop(kind):
    """The closed loop of plant ``kind`` (``CARTPOLE``, ``TANK`` or ``VDP``), for numba to
    compile: a
    closure over the integer ``kind`` alone (numba keys a closure's disk cache on the
    values it closes over; a compiled function there would change the key in every
    process). ``kind`` is a constant of the loop, so numba drops the other plant's branch
    before typing it, and the loop is compiled as it stands (written as a function inlined
    into one small function per plant, the copy numba makes of it cost more than the rest
    of its compile). A kind without a compiled loop is refused here, not run as another.
    """
    if kind not in (CARTPOLE, TANK, VDP):
        raise ValueError(
            f"no compiled closed loop for plant kind {kind!r}; kinds: CARTPOLE, TANK, VDP"
        )

    def run_chunk(args):
        """Closed-loop periods ``[k_start, k_stop)`` of a block of runs, in place; ``args``
        is a :class:`ChunkArgs`. Returns the number of slots in use (a run that ended in
        the last period gives its slot up at the next chunk's start).

        The block holds its runs in slots: slot ``b < live`` is run ``rows[b]`` of the batch,
        with its state column ``xs[:, b]``, error integral ``z[b]``, super-twisting state
        ``w[b]``, held command
        ``command[b]`` and plant parameters ``p[:, b]``, all carried between chunks. The slots
        of runs that have ended (``alive`` false: they ran away here, or the caller stopped
        them) are closed up at the next period, so only live runs are stepped. Rows of
        ``laws``, ``nominal``, ``valid``, ``alive``, the run-major trace ``state_out (n, nt,
        nx)`` and ``signals (len(SIGNALS), n, nt)``, and columns of the disturbance per
        sub-step ``dist ((k_stop - k_start) nsub, n)`` (or one column for all runs) are the
        batch's. A run whose control or state runs away is marked in ``valid``/``alive``;
        nothing of a run is written past the period it ended in (the caller fills that
        with NaN). Each period computes the law run by run, then steps the live runs at
        once. With the GIL released, threads run disjoint blocks of one batch; no two write
        the same cache line. The law's nominal model is the plant's own (the caller checks
        that; a PID's rows never call it).
        """
        rows = args.rows
        live = args.live
        xs = args.xs
        clock = np.empty(xs.shape[1], dtype=np.int64)  # the block's runs share one clock
        z = args.z
        w = args.w
        command = args.command
        p = args.p
        k_start = args.k_start
        k_stop = args.k_stop
        nsub = args.nsub
        h = args.h
        period = args.period
        ref = args.ref
        dist = args.dist
        nominal = args.nominal
        laws = args.laws
        relative_degree = args.relative_degree
        input_sign = args.input_sign
        oi = args.oi
        vi = args.vi
        lo = args.lo
        hi = args.hi
        state_out = args.state_out
        signals = args.signals
        valid = args.valid
        alive = args.alive
        swinging = args.swinging
        sw = args.sw
        swing_state = args.swing_state
        mode_out = args.mode_out
        wrap = args.wrap
        track = args.track
        track_margin = args.track_margin
        left = args.left
        delay = args.delay
        ring = args.ring
        trace = args.trace
        sums = args.sums
        late_from = args.late_from
        w0 = args.w0
        w1 = args.w1
        f0 = args.f0
        up = args.up
        phi = args.phi
        noisy = args.noisy
        noise = args.noise
        nx = xs.shape[0]
        shared = dist.shape[1] == 1
        block_dist = np.empty((nsub, xs.shape[1]))  # this period's disturbance of the block
        ended = True  # the caller may have stopped runs since the last chunk
        for k in range(k_start, k_stop):
            if ended:
                live = _compact(live, rows, xs, z, w, command, p, alive)
                ended = False
                if live == 0:
                    return 0
            r, r_dot, r_ddot = ref[k, 0], ref[k, 1], ref[k, 2]
            j0 = (k - k_start) * nsub
            for j in range(nsub):
                for b in range(live):
                    block_dist[j, b] = dist[j0 + j, 0] if shared else dist[j0 + j, rows[b]]
            ended = False
            for b in range(live):
                i = rows[b]
                # the true output (recorded), and what the controller reads: the state
                # plus this period's sensor noise where there is some
                y = xs[oi, b]
                ym = y + noise[k, i, oi] if noisy else y
                if wrap:
                    y = np.pi - np.mod(np.pi - y, 2.0 * np.pi)
                    ym = np.pi - np.mod(np.pi - ym, 2.0 * np.pi) if noisy else y
                y_dot = xs[vi, b] if vi >= 0 else 0.0
                if noisy and vi >= 0:
                    y_dot += noise[k, i, vi]
                e = r - ym  # the law's error
                e_dot = r_dot - y_dot
                e_true = r - y
                integrand = 0.0  # the full-state LQR's integral sums the cart
                # one call per plant, not affine(kind, ...): numba then types only this
                # plant's model (the dispatch costs 0.1 s of every cold compile)
                if kind == TANK:
                    u, u_eq, u_sw, s, direction = law_row(
                        tank_affine,
                        kind,
                        ym,
                        y_dot,
                        e,
                        e_dot,
                        z[b],
                        w[b],
                        r_dot,
                        r_ddot,
                        laws,
                        nominal,
                        i,
                        relative_degree,
                        input_sign,
                    )
                elif kind == CARTPOLE and swinging:
                    cart_x, cart_v = xs[0, b], xs[2, b]
                    if noisy:
                        cart_x += noise[k, i, 0]
                        cart_v += noise[k, i, 2]
                    u, u_eq, u_sw, s, mode = swingup_row(
                        i,
                        ym,
                        y_dot,
                        cart_x,
                        cart_v,
                        sw,
                        swing_state,
                        laws,
                        nominal,
                        input_sign,
                        period,
                    )
                    if trace:
                        mode_out[i, k] = np.int8(mode)
                    direction = 0.0
                elif kind == CARTPOLE and laws[i, IS_STATE_LQR] > 0.5:
                    # the full-state LQR (CartPoleLQR): F = -K (x, theta - theta_r, x',
                    # theta' - theta_r') - k_i xi, xi the cart's integral
                    cart_x, cart_v = xs[0, b], xs[2, b]
                    if noisy:
                        cart_x += noise[k, i, 0]
                        cart_v += noise[k, i, 2]
                    theta = np.pi - np.mod(np.pi - (ym - r), 2.0 * np.pi)
                    k_i = laws[i, KI]
                    u = state_lqr(laws, i, LQR_K, k_i, cart_x, theta, cart_v, y_dot - r_dot, z[b])
                    u_eq, u_sw, s = u, 0.0, np.nan
                    direction = -np.sign(k_i)
                    integrand = cart_x
                elif kind == CARTPOLE:
                    u, u_eq, u_sw, s, direction = law_row(
                        cartpole_affine,
                        kind,
                        ym,
                        y_dot,
                        e,
                        e_dot,
                        z[b],
                        w[b],
                        r_dot,
                        r_ddot,
                        laws,
                        nominal,
                        i,
                        relative_degree,
                        input_sign,
                    )
                else:
                    u, u_eq, u_sw, s, direction = law_row(
                        vdp_affine,
                        kind,
                        ym,
                        y_dot,
                        e,
                        e_dot,
                        z[b],
                        w[b],
                        r_dot,
                        r_ddot,
                        laws,
                        nominal,
                        i,
                        relative_degree,
                        input_sign,
                    )
                if not swinging:  # the swing-up keeps its own state
                    lo_z, hi_z = laws[i, AW_LO], laws[i, AW_HI]
                    if laws[i, IS_STATE_LQR] > 0.5:
                        z[b] = next_cart_integral(
                            z[b], integrand, period, u, laws[i, KI], lo_z, hi_z
                        )
                    else:
                        z[b] = next_integral(z[b], e, period, u, direction, lo_z, hi_z)
                    w[b] = next_twist(w[b], s, period, u, direction, laws, i)
                applied = min(max(u, lo), hi)
                # the command the plant gets: the one of delay[i] periods before (0 until
                # the first arrives), through the run's ring of commands in transit
                size = ring.shape[1]
                if size == 1:  # no delay: the command acts in its own period
                    actuated = applied
                else:
                    ring[i, k % size] = applied
                    late = k - delay[i]
                    actuated = ring[i, late % size] if late >= 0 else 0.0
                if trace:
                    dmean = 0.0
                    for j in range(nsub):
                        dmean += block_dist[j, b]
                    for c in range(nx):
                        state_out[i, k, c] = xs[c, b]
                    signals[OUTPUT, i, k] = y
                    signals[REFERENCE, i, k] = r
                    signals[ERROR, i, k] = e_true
                    signals[SLIDING, i, k] = s
                    signals[CONTROL, i, k] = u
                    signals[CONTROL_EQ, i, k] = u_eq
                    signals[CONTROL_SW, i, k] = u_sw
                    signals[APPLIED, i, k] = actuated
                    signals[DISTURBANCE, i, k] = dmean / nsub
                    signals[ERROR_RATE, i, k] = e_dot if vi >= 0 else np.nan
                else:
                    cart = xs[0, b] if kind == CARTPOLE else 0.0
                    # (the pole's angle wrapped for the swing-up's criteria: the cart-pole's)
                    angle = abs_wrapped(xs[oi, b]) if kind == CARTPOLE else 0.0
                    add_sample(
                        sums,
                        i,
                        k,
                        e_true,
                        actuated,
                        s,
                        cart,
                        angle,
                        late_from,
                        w0,
                        w1,
                        f0,
                        up,
                        phi[i],
                    )
                if np.abs(applied) < RUNAWAY:
                    command[b] = actuated
                else:
                    _drop(b, i, k, xs, command, valid, alive)
                    ended = True
            clock[:live] = k * nsub
            if kind == TANK:
                advance(tank_step, xs, command, block_dist, nsub, clock, h, p, live)
            elif kind == CARTPOLE:
                for b in range(live):
                    cartpole_channel(xs, b, p)
                advance(cartpole_step, xs, command, block_dist, nsub, clock, h, p, live)
            else:
                advance(vdp_step, xs, command, block_dist, nsub, clock, h, p, live)
            for b in range(live):
                if alive[rows[b]]:
                    for c in range(nx):
                        if not np.abs(xs[c, b]) < RUNAWAY:
                            _drop(b, rows[b], k, xs, command, valid, alive)
                            ended = True
                            break
                # a cart that comes within the margin of its track's end leaves the run
                if kind == CARTPOLE and alive[rows[b]]:
                    if np.abs(xs[0, b]) >= track[rows[b]] - track_margin:
                        left[rows[b]] = True
                        _drop(b, rows[b], k, xs, command, valid, alive)
                        ended = True
        return live

    return run_chunk


@jit(inline="always")
def _drop(b, i, k, xs, command, valid, alive):
    """Run ``i`` (slot ``b``) ran away in period ``k``: its samples end there; zeroed, it
    steps harmlessly to the period's end, then leaves its slot."""
    valid[i] = k + 1
    alive[i] = False
    command[b] = 0.0
    for c in range(xs.shape[0]):
        xs[c, b] = 0.0


@jit(inline="always")
def _compact(live, rows, xs, z, w, command, p, alive):
    """Close the gaps ended runs leave in the first ``live`` slots, in order; the number of
    slots still in use."""
    kept = 0
    for b in range(live):
        if alive[rows[b]]:
            if kept != b:
                rows[kept], z[kept], w[kept], command[kept] = rows[b], z[b], w[b], command[b]
                for c in range(xs.shape[0]):
                    xs[c, kept] = xs[c, b]
                for c in range(p.shape[0]):
                    p[c, kept] = p[c, b]
            kept += 1
    return kept


# the closed loop of each plant kind; the law's model must be the plant's own kind or
# NO_MODEL (a PID), see smcsim.sim.fused.supported
_compile_loop = jit(error_model="numpy", nogil=True)
run_cartpole = _compile_loop(_closed_loop(CARTPOLE))
run_tank = _compile_loop(_closed_loop(TANK))
run_vdp = _compile_loop(_closed_loop(VDP))
RUN_CHUNK = {CARTPOLE: run_cartpole, TANK: run_tank, VDP: run_vdp}
