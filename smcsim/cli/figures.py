"""The paper's result figures regenerated from our runs (``smcsim figures``).

Each figure is a small function over the scenario API (no copy of the simulation code)
that draws the same quantities, axes and units as the paper's, the compared controllers
in one plot, and the paper's claimed numbers where it states them. matplotlib is an
optional extra (``pip install 'smcsim[plots]'``). Files are PNG, written atomically.

=====  ==========================================================================
Fig.   content
=====  ==========================================================================
3      cart-pole output under d = 10 sin t: PID-SMC vs the equivalent-control law
4      cart-pole error under d = 10 sin t, PID-SMC
5      cart-pole output after the impulse 1000 delta(10 t): PID, 1-SMC, PID-SMC
6      the same, transient
7      cart-pole transient under d = 10 sin t: 1-SMC vs PID-SMC, Table 2 annotated
9      conical tank level and set points, PID-SMC
10     Van der Pol: (a) tracking of y_d = 0.1 sin t, (b) error, (c) control force
11     Van der Pol tracking with the PID switching parameters (pid-smc-eq beside pid-smc)
=====  ==========================================================================
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from smcsim import scenarios as sc
from smcsim.cli.report import format_value
from smcsim.io import atomic_write_bytes
from smcsim.result import SimResult

__all__ = ["FIGURES", "draw", "write_figures"]

LABELS = {"pid": "PID", "smc": "1-SMC", "pid-smc-eq": "PID-SMC (eq.)", "pid-smc": "PID-SMC"}


def _plt():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ValueError("smcsim figures needs matplotlib: pip install 'smcsim[plots]'") from None
    return plt


def _runs(name: str, controllers, overrides: Mapping[str, Any] | None = None):
    config = sc.load(name, dict(overrides or {}))
    return config, {c: sc.run(config, c) for c in controllers}


def _line(ax, result: SimResult, values, label: str, **kw) -> None:
    ax.plot(result.time, values[0], label=label, linewidth=1.2, **kw)


def _finish(ax, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)


def fig3(plt):
    _, runs = _runs("cartpole-balance", ("pid-smc-eq", "pid-smc"))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for c, r in runs.items():
        _line(ax, r, r.output, LABELS[c])
    _finish(ax, "time (s)", "theta (rad)", "Fig. 3: output with d = 10 sin t")
    return fig


def fig4(plt):
    _, runs = _runs("cartpole-balance", ("pid-smc",))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    r = runs["pid-smc"]
    _line(ax, r, r.error, "PID-SMC")
    _finish(ax, "time (s)", "error e = theta_r - theta (rad)", "Fig. 4: error with d = 10 sin t")
    return fig


def _impulse(plt, title: str, until: float | None):
    config, runs = _runs("cartpole-impulse", ("pid", "smc", "pid-smc"))
    t0 = config["dist_time"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for c, r in runs.items():
        _line(ax, r, r.output, LABELS[c])
    if until is not None:
        ax.set_xlim(t0 - 0.05, until)
        ax.set_ylim(-2.5, 2.5)
    ax.axvline(t0, color="grey", linestyle=":", linewidth=1)
    where = (t0 + 0.02, -2.0 if until else -20)
    ax.annotate(f"impulse of area 100 (1000 delta(10 t)) at t = {t0:g} s", where, fontsize=8)
    _finish(ax, "time (s)", "theta (rad)", title)
    return fig


def fig5(plt):
    return _impulse(plt, "Fig. 5: output after d = 1000 delta(10 t)", None)


def fig6(plt):
    return _impulse(plt, "Fig. 6: transient after d = 1000 delta(10 t)", 1.0)


def fig7(plt):
    config, runs = _runs("cartpole-balance", ("smc", "pid-smc"))
    paper = config.scenario.paper_table or {}
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for c, r in runs.items():
        m = sc.scenario_metrics(config, r)
        p = paper.get(c, {})
        rise, settle = (format_value(k, m[k]) for k in ("rise_time_s", "settling_time_s"))
        ours = f"ours rise {rise} s, 2 % settling {settle}"
        claimed = f"paper {p.get('rise_time_s')} / {p.get('settling_time_s')} s"
        _line(ax, r, r.output, f"{LABELS[c]}: {ours}; {claimed}")
    ax.set_xlim(0, 1.5)
    _finish(ax, "time (s)", "theta (rad)", "Fig. 7: transient with d = 10 sin t (Table 2)")
    return fig


def fig9(plt):
    _, runs = _runs("tank-leak", ("pid-smc",))
    r = runs["pid-smc"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    _line(ax, r, r.output, "level h, PID-SMC")
    _line(ax, r, r.reference, "set point", linestyle="--")
    ax.axvline(800, color="grey", linestyle=":", linewidth=1)
    ax.annotate("leak opens", (805, 21), fontsize=8)
    _finish(ax, "time (s)", "level (cm)", "Fig. 9: conical tank level")
    return fig


def fig10(plt):
    _, runs = _runs("vdp-track", ("pid-smc",))
    r = runs["pid-smc"]
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    _line(axes[0], r, r.output, "y = x1")
    _line(axes[0], r, r.reference, "y_d = 0.1 sin t", linestyle="--")
    _finish(axes[0], "", "y", "Fig. 10 (a): tracking, d = 10 sin t")
    _line(axes[1], r, r.error, "e = y_d - y")
    _finish(axes[1], "", "error", "(b) error")
    _line(axes[2], r, r.applied, "u")
    axes[2].set_ylim(-30, 30)
    _finish(axes[2], "time (s)", "control u", "(c) control force (clipped axis; max |u| at t = 0)")
    fig.tight_layout()
    return fig


def fig11(plt):
    _, runs = _runs("vdp-track", ("pid-smc-eq", "pid-smc"))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for c, r in runs.items():
        _line(ax, r, r.output, LABELS[c])
    r = runs["pid-smc"]
    _line(ax, r, r.reference, "y_d = 0.1 sin t", linestyle="--")
    _finish(ax, "time (s)", "y", "Fig. 11: tracking with the PID switching parameters")
    return fig


FIGURES: dict[int, Callable] = {
    3: fig3,
    4: fig4,
    5: fig5,
    6: fig6,
    7: fig7,
    9: fig9,
    10: fig10,
    11: fig11,
}


def draw(number: int):
    """The matplotlib figure of the paper's Fig. ``number``."""
    if number not in FIGURES:
        raise ValueError(f"no figure {number}; figures: {', '.join(map(str, FIGURES))}")
    return FIGURES[number](_plt())


def write_figures(out: str | Path, only: list[int] | None = None) -> list[Path]:
    """Write ``fig<N>.png`` for each figure (or those in ``only``) into ``out`` (created
    if missing)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OSError(f"--out {out}: is a file, expected a folder")
    plt = _plt()
    numbers = only or list(FIGURES)
    for n in numbers:
        if n not in FIGURES:
            raise ValueError(f"no figure {n}; figures: {', '.join(map(str, FIGURES))}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OSError(f"--out {out}: cannot create the folder ({err.strerror})") from None
    paths = []
    for n in numbers:
        fig = FIGURES[n](plt)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
        plt.close(fig)
        paths.append(atomic_write_bytes(out / f"fig{n}.png", buf.getvalue(), "--out"))
    return paths
