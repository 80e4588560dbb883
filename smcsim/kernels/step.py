"""The plants stepped by kind, a block of runs at a time (the compiled form of
:class:`smcsim.plants.base.AnalyticPlant`'s stepper). A plant's step
(``cartpole_step``, ``tank_step``, ``vdp_step``) advances one run by one sub-step: state
column ``b`` of ``xs (nx, b)`` and of its parameters ``p (k, b)``, command ``u`` and
disturbance ``dj`` held over the step, physics step index ``step``. Each run keeps its
own clock: ``k0 (b,)`` is the physics step each run starts the call at (the runs of an
environment restart their episodes at different times).
"""

from __future__ import annotations

import numpy as np

from smcsim.kernels._cache import jit
from smcsim.kernels.cartpole import cartpole_channel, cartpole_step
from smcsim.kernels.layout import CARTPOLE, TANK, VDP
from smcsim.kernels.tank import tank_step
from smcsim.kernels.vdp import vdp_step


@jit(inline="always")
def advance(step_fn, xs, u, d, m, k0, h, p, size):
    """Advance the first ``size`` runs of a block in place with ``step_fn`` over ``m``
    sub-steps of ``h`` from physics steps ``k0 (b,)`` with the commands ``u`` held: state
    columns ``xs (nx, b)``, parameter columns ``p (k, b)`` and the disturbance
    ``d (m, b)``, a row per sub-step.

    The loop over runs is innermost, so the compiler vectorises it; each run's arithmetic
    is that of a run stepped alone."""
    for j in range(m):
        for b in range(size):
            step_fn(xs, b, u[b], d[j, b], k0[b] + j, h, p)


@jit(inline="always")
def advance_split(step_fn, xs, u, d, m, k0, h, p, size):
    """:func:`advance` with a command per sub-step, ``u (m, b)`` like ``d``: a delay of
    physics steps that splits the period between two commands."""
    for j in range(m):
        for b in range(size):
            step_fn(xs, b, u[j, b], d[j, b], k0[b] + j, h, p)


@jit()
def advance_batch_split(kind, x, u, d, k0, h, p):
    """:func:`advance_batch` over one period whose command changes within it: ``u (n, m)``,
    a command per sub-step (the cart-pole's channel forces taken at the period's start, as
    for a held command)."""
    xs = np.ascontiguousarray(x.T)
    ut = np.ascontiguousarray(u.T)
    dt = np.ascontiguousarray(d.T)
    pt = np.ascontiguousarray(p.T)
    if kind == CARTPOLE:
        for b in range(xs.shape[1]):
            cartpole_channel(xs, b, pt)
        advance_split(cartpole_step, xs, ut, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    elif kind == TANK:
        advance_split(tank_step, xs, ut, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    elif kind == VDP:
        advance_split(vdp_step, xs, ut, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    else:
        raise ValueError("advance_batch_split: unknown plant kind")
    return np.ascontiguousarray(xs.T)


@jit()
def advance_batch(kind, x, u, d, k0, h, p):
    """States ``x (n, nx)`` of plant ``kind`` advanced over ``d.shape[1]`` sub-steps
    (``d (n, m)``, parameter rows ``p (n, k)``) from physics steps ``k0 (n,)``: a new
    ``(n, nx)`` array."""
    xs = np.ascontiguousarray(x.T)
    dt = np.ascontiguousarray(d.T)
    pt = np.ascontiguousarray(p.T)
    if kind == CARTPOLE:  # the channel's forces from the state at the call's start
        for b in range(xs.shape[1]):
            cartpole_channel(xs, b, pt)
        advance(cartpole_step, xs, u, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    elif kind == TANK:
        advance(tank_step, xs, u, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    elif kind == VDP:
        advance(vdp_step, xs, u, dt, dt.shape[0], k0, h, pt, xs.shape[1])
    else:
        raise ValueError("advance_batch: unknown plant kind")
    return np.ascontiguousarray(xs.T)
