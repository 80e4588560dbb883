"""The record of a Ctrl-C, which a library may have swallowed on its way.

It imports nothing: the command's entry point (:mod:`smcsim._entry`) loads it before it
installs its SIGINT handler, so that handler is in place within milliseconds of start-up.
"""

from __future__ import annotations

__all__ = ["Interrupt", "check_interrupt", "from_interrupt"]


class Interrupt:
    """Whether a Ctrl-C has come (set by the command's SIGINT handler, :mod:`smcsim._entry`)."""

    seen = False


def check_interrupt() -> None:
    """Raise ``KeyboardInterrupt`` if a Ctrl-C came and was swallowed on its way: a library
    whose optional import (``try: import ... except ImportError``) was interrupted goes on
    without its module and without the interrupt. Called where a command starts its work."""
    if Interrupt.seen:
        raise KeyboardInterrupt


def from_interrupt(err: BaseException | None) -> bool:
    """Whether ``err`` is a Ctrl-C, or was raised while one unwound: C code or a library
    that meets a KeyboardInterrupt may raise an error of its own in its place (an
    extension module's ``ImportError``; ``zipfile``'s "Can't close the ZIP file" when a
    Ctrl-C lands inside ``numpy.savez``), with the interrupt as its cause or context."""
    seen: set[int] = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False
