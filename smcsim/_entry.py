"""The ``smcsim`` command's entry point: Ctrl-C is one line and exit status 130 at any
moment, the imports of numpy, numba and MuJoCo included.

It imports nothing heavy itself (``smcsim/__init__`` loads its names lazily), so the
interrupt handler is in place before the command line module and its dependencies load.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Sequence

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


def main(argv: Sequence[str] | None = None) -> int:
    try:
        from smcsim.cli import main as run

        code = run(argv)
    except KeyboardInterrupt:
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
