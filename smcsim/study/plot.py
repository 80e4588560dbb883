"""A study's success map (two axes) or success curves (one axis) as a PNG, with
matplotlib (the optional extra ``smcsim[plots]``)."""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np

from smcsim.io import AtomicFile

__all__ = ["check_plot", "plot_study"]


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ValueError(MISSING) from None
    return plt


MISSING = "--plot needs matplotlib: pip install 'smcsim[plots]'"


def check_plot(design) -> None:
    """Before a study runs: ``ValueError`` unless ``--plot`` can draw it (matplotlib is
    installed, and the study has one or two grid or list axes)."""
    if importlib.util.find_spec("matplotlib") is None:
        raise ValueError(MISSING)
    if len(design.axes) not in (1, 2):
        raise ValueError(
            f"--plot needs a study with one or two grid or list axes, this one has "
            f"{len(design.axes)}"
        )


def plot_study(path: str, outcome, summary: dict[str, Any]) -> None:
    """One panel per controller over two axes, or one curve per controller over one."""
    axes = outcome.design.axes
    if len(axes) not in (1, 2):
        raise ValueError("--plot needs a study with one or two grid or list axes")
    plt = _pyplot()
    names = list(summary)
    scenario = outcome.study.scenario
    if len(axes) == 1:
        ((axis, values),) = axes
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        x = np.arange(len(values)) if any(isinstance(v, str) for v in values) else values
        for name in names:
            cells = summary[name]["cells"]
            rate = np.array([c["success_rate"] for c in cells]) * 100
            lo = np.array([c["success_rate_95ci"][0] for c in cells]) * 100
            hi = np.array([c["success_rate_95ci"][1] for c in cells]) * 100
            (line,) = ax.plot(x, rate, marker="o", label=name)
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.15)
        ax.set_xlabel(axis)
        ax.set_ylabel("success (%), 95 % Wilson band")
        ax.set_ylim(-2, 102)
        ax.legend(fontsize=8)
        ax.set_title(f"{scenario}: success against {axis}", fontsize=10)
    else:
        (name_a, values_a), (name_b, values_b) = axes
        fig, panels = plt.subplots(
            1,
            len(names),
            figsize=(3.2 * len(names) + 1.0, 3.4),
            squeeze=False,
            constrained_layout=True,
        )
        image = None
        for ax, name in zip(panels[0], names, strict=True):
            table = np.full((len(values_a), len(values_b)), np.nan)
            ia = {v: k for k, v in enumerate(values_a)}
            ib = {v: k for k, v in enumerate(values_b)}
            for c in summary[name]["cells"]:
                table[ia[c[name_a]], ib[c[name_b]]] = 100 * c["success_rate"]
            image = ax.imshow(table, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0, vmax=100)
            ax.set_xticks(
                range(len(values_b)),
                [f"{v:g}" if not isinstance(v, str) else v for v in values_b],
                fontsize=7,
            )
            ax.set_yticks(
                range(len(values_a)),
                [f"{v:g}" if not isinstance(v, str) else v for v in values_a],
                fontsize=7,
            )
            ax.set_xlabel(name_b, fontsize=8)
            ax.set_ylabel(name_a, fontsize=8)
            ax.set_title(name, fontsize=9)
        fig.colorbar(image, ax=panels[0].tolist(), label="success (%)")
        fig.suptitle(f"{scenario}: success over {name_a} x {name_b}", fontsize=10)
    out = AtomicFile(path, "--plot")
    try:
        fig.savefig(out.tmp, dpi=110, format="png")
    except BaseException:
        out.discard()
        raise
    finally:
        plt.close(fig)
    out.commit()
