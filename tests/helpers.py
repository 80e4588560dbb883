"""Helpers shared by the tests that start real processes."""

from __future__ import annotations

import subprocess
import threading


def read_until(proc: subprocess.Popen, prefix: str, timeout: float = 120.0) -> str:
    """The first line of ``proc``'s stdout that starts with ``prefix``.

    Fails with everything the process printed if it ends first; a process that prints
    nothing of the kind within ``timeout`` s is killed, which fails the same way.
    """
    watchdog = threading.Timer(timeout, proc.kill)
    watchdog.start()
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if line.startswith(prefix):
                return line
    finally:
        watchdog.cancel()
    raise AssertionError("".join(lines) + (proc.stderr.read() if proc.stderr else ""))
