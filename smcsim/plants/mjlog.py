"""MuJoCo's warnings routed through Python instead of ``MUJOCO_LOG.TXT``.

Without a user handler MuJoCo prints each warning and appends it to ``MUJOCO_LOG.TXT``
in the working directory. smcsim installs its own handler when it loads MuJoCo (any
MuJoCo model, plant or policy of smcsim; importing smcsim for the analytic plants does
not load MuJoCo), or when it is imported after MuJoCo: inside :func:`capture` (every
:func:`smcsim.simulate` call) the messages are collected and end up in
:attr:`smcsim.SimResult.warnings`; elsewhere each becomes a Python
:class:`MujocoWarning`. The handler is safe to call from MuJoCo's worker threads.
"""

from __future__ import annotations

import sys
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["MujocoWarning", "capture", "install"]


class MujocoWarning(RuntimeWarning):
    """A warning raised by MuJoCo (e.g. an unstable simulation)."""


_lock = threading.Lock()
_buffers: list[list[str]] = []


def _handler(message: str) -> None:
    with _lock:
        if _buffers:
            _buffers[-1].append(str(message))
            return
    warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)


def install() -> None:
    """Make :func:`_handler` MuJoCo's warning handler (idempotent; loads MuJoCo)."""
    import mujoco

    if mujoco.get_mju_user_warning() is not _handler:
        mujoco.set_mju_user_warning(_handler)


@contextmanager
def capture() -> Iterator[list[str]]:
    """Collect MuJoCo's warnings raised inside the block into the yielded list.

    Another library's handler (dm_control installs one) is restored afterwards. Where
    MuJoCo is not loaded, nothing of it can warn: the list stays empty.
    """
    mujoco = sys.modules.get("mujoco")
    if mujoco is None:
        yield []
        return
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_handler)
    buf: list[str] = []
    with _lock:
        _buffers.append(buf)
    try:
        yield buf
    finally:
        with _lock:
            _buffers.remove(buf)
        mujoco.set_mju_user_warning(previous if previous is not None else _handler)


MAX_KEPT = 20


def summarize(messages: list[str]) -> tuple[str, ...]:
    """Distinct messages in order of first appearance, a count where repeated, at most
    ``MAX_KEPT`` of them (then one line saying how many more)."""
    counts: dict[str, int] = {}
    for msg in messages:
        counts[msg] = counts.get(msg, 0) + 1
    out = [m if c == 1 else f"{m} (x{c})" for m, c in counts.items()]
    if len(out) > MAX_KEPT:
        out = [*out[:MAX_KEPT], f"... and {len(out) - MAX_KEPT} more distinct MuJoCo warnings"]
    return tuple(out)


if "mujoco" in sys.modules:  # loaded before smcsim: route its warnings from now on
    install()
