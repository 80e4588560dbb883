"""One progress bar for every long command (``tqdm`` on stderr, quiet when not a terminal)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tqdm import tqdm

__all__ = ["bar", "fraction_callback"]


def _enabled(disable: bool | None) -> bool:
    if disable is not None:
        return not disable
    return sys.stderr.isatty()


@contextmanager
def bar(
    label: str, total: float, *, unit: str = "it", disable: bool | None = None
) -> Iterator[tqdm]:
    """A ``tqdm`` bar on stderr; ``disable=None`` shows it only on a terminal."""
    with tqdm(
        total=total,
        desc=label,
        unit=unit,
        file=sys.stderr,
        disable=not _enabled(disable),
        leave=True,
        dynamic_ncols=True,
    ) as progress:
        yield progress


@contextmanager
def fraction_callback(
    label: str, *, disable: bool | None = None
) -> Iterator[Callable[[float], None]]:
    """A ``progress(fraction)`` callback for :func:`smcsim.simulate`, drawn as a bar in %."""
    with bar(label, 100, unit="%", disable=disable) as progress:

        def report(fraction: float) -> None:
            progress.update(round(100 * fraction) - progress.n)

        yield report
