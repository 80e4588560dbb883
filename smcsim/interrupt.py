"""The record of a Ctrl-C, which a library may have swallowed on its way.

It imports nothing: the command's entry point (:mod:`smcsim._entry`) loads it before it
installs its SIGINT handler, so that handler is in place within milliseconds of start-up.
"""

from __future__ import annotations

__all__ = ["Interrupt", "check_interrupt"]


class Interrupt:
    """Whether a Ctrl-C has come (set by the command's SIGINT handler, :mod:`smcsim._entry`)."""

    seen = False


def check_interrupt() -> None:
    """Raise ``KeyboardInterrupt`` if a Ctrl-C came and was swallowed on its way: a library
    whose optional import (``try: import ... except ImportError``) was interrupted goes on
    without its module and without the interrupt. Called where a command starts its work."""
    if Interrupt.seen:
        raise KeyboardInterrupt
