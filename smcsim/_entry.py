"""The ``smcsim`` command's entry point: Ctrl-C is one line and exit status 130 at any
moment, the imports of numpy, numba and MuJoCo included.

It imports nothing heavy itself (``smcsim/__init__`` loads its names lazily), so the
interrupt handler is in place before the command line module and its dependencies load.
Five ways a Ctrl-C can go astray are handled: an extension module interrupted while it
initialises raises an ``ImportError`` caused by the KeyboardInterrupt, or one of its own in
its place (numpy's ``PyCapsule_Import`` of ``datetime``): after a Ctrl-C, any error the
command ends with is reported as the interrupt; a library that
catches that ``ImportError`` (an optional module) drops the interrupt, so the command
checks for one before it starts its work
(:func:`smcsim.interrupt.check_interrupt`); a KeyboardInterrupt
raised in a C callback (numba's compiler) is dropped as "unraisable", so it is sent again;
and CPython kills a process at exit whose KeyboardInterrupt passed through such C code,
so an interrupted command leaves with ``os._exit(130)`` once its clean-up has run.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Sequence

from smcsim.interrupt import Interrupt, from_interrupt

__all__ = ["main"]

INTERRUPTED = 130  # 128 + SIGINT, as a shell reports a process ended by Ctrl-C


def _leave_interrupted() -> None:
    """Exit with status 130 now, the streams flushed (the interrupt already reported)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(INTERRUPTED)


def _late_interrupt(signum: int, frame: object) -> None:
    """A Ctrl-C while the interpreter shuts down, after the command has returned."""
    sys.stderr.write("smcsim: interrupted\n")
    _leave_interrupted()


def _on_sigint(signum: int, frame: object) -> None:
    Interrupt.seen = True
    raise KeyboardInterrupt


def _unraisable(unraisable) -> None:
    """``sys.unraisablehook`` of the command. A Ctrl-C that landed in a C callback (numba's
    compiler calls back into Python through ctypes) is printed and dropped there: it is
    sent again a moment later, from another thread, so that it is raised where Python can
    handle it (and again, should it land in a callback once more). After a Ctrl-C, the
    errors of objects it left half made (their destructors) are not news: not printed."""
    if issubclass(unraisable.exc_type, KeyboardInterrupt):
        again = threading.Timer(0.01, os.kill, (os.getpid(), signal.SIGINT))
        again.daemon = True
        again.start()
    elif not Interrupt.seen:
        sys.__unraisablehook__(unraisable)


def main(argv: Sequence[str] | None = None) -> int:
    sys.unraisablehook = _unraisable
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _on_sigint)
    try:
        from smcsim.cli import main as run

        code = run(argv)
    except BaseException as err:
        # after a Ctrl-C, whatever its unwinding raised is the interrupt: C code that meets
        # one (numpy's import of datetime) may raise its own ImportError in its place
        if not (from_interrupt(err) or Interrupt.seen):
            raise
        print("smcsim: interrupted", file=sys.stderr)
        code = INTERRUPTED
    if code == INTERRUPTED:
        # CPython remembers a KeyboardInterrupt raised inside C code that ran Python source
        # (an extension module's import) and, at exit, kills the process with SIGINT even
        # though it was handled; the clean-up has run, so leave with the status we give
        _leave_interrupted()
    signal.signal(signal.SIGINT, _late_interrupt)
    return code


if __name__ == "__main__":
    sys.exit(main())
