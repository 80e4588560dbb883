"""Result files that are whole or absent.

Every file smcsim writes (``--json``, ``--rrd``, CSV chunks, checkpoints) is written to a
temporary file in the target's folder and renamed over the target only once complete,
so an error or Ctrl-C leaves either the previous file or none, never a partial one. A
symlink is written through (its target is replaced, the link stays), and a new file gets
the permissions a plain ``open()`` would give it (``0666`` less the umask); a file that
already exists keeps its mode.

No temporary file outlives its process's work. Ctrl-C and SIGTERM are held back while a
temporary file is created and registered, and while it is renamed
and unregistered, so every temporary file that exists is in :data:`PENDING`;
:func:`discard_pending` removes them (the command line calls it as every command ends,
however it ends). A process killed outright (SIGKILL) cannot clean up: its temporary
files carry its process id (``.NAME.PID.XXXX.tmp``), and the first write of the next
process to the same target removes those of processes that no longer run.

:func:`check_output_path` is called for every output option before any simulation
starts, so a missing folder or a directory given as a file is a one-line error naming
the option, not a failure after minutes of work.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "PENDING",
    "AtomicFile",
    "atomic_write_bytes",
    "atomic_write_json",
    "check_output_path",
    "discard_pending",
    "to_jsonable",
]

PENDING: set[Path] = set()  # the temporary files of this process not yet renamed or removed

_HELD = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM acted on only after the block.

    Python runs signal handlers in the main thread between bytecodes, and the kernel hands
    a process's signal to any thread that does not block it (the engine's threads), so
    masking the signal in the main thread would not keep the handler out of the block:
    the handlers are swapped for ones that note the signal, and each noted signal is
    passed to its own handler once the block is done. Elsewhere than the main thread no
    handler runs at all, so nothing is swapped.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []
    before = {sig: signal.signal(sig, lambda signum, frame: noted.append(signum)) for sig in _HELD}
    try:
        yield
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(noted):
            handler = before[sig]
            if callable(handler):
                handler(sig, None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), sig)


def discard_pending() -> None:
    """Remove every temporary file of this process that was neither committed nor
    discarded (an interrupted write)."""
    with _signals_held():
        for tmp in list(PENDING):
            with contextlib.suppress(OSError):
                tmp.unlink()
            PENDING.discard(tmp)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


_SWEPT: set[Path] = set()  # targets whose dead writers' leftovers this process removed


def _remove_stale(target: Path) -> None:
    """Remove the temporary files of ``target`` left by processes that no longer run; once
    per target and process (what dies later is this process's own, in :data:`PENDING`)."""
    if target in _SWEPT:
        return
    _SWEPT.add(target)
    pattern = re.compile(re.escape(f".{target.name}.") + r"(\d+)\.[^.]+\.tmp")
    with contextlib.suppress(OSError):
        for entry in os.scandir(target.parent):
            match = pattern.fullmatch(entry.name)
            if match and int(match.group(1)) != os.getpid() and not _pid_alive(int(match.group(1))):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types; non-finite floats become ``null``."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):
        return to_jsonable(obj.tolist())
    if hasattr(obj, "value") and isinstance(obj.value, str):
        return obj.value
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _resolved(path: str | os.PathLike) -> Path:
    """The file a write to ``path`` lands in: a symlink's target, else ``path`` itself."""
    target = Path(path)
    return Path(os.path.realpath(target)) if target.is_symlink() else target


def check_output_path(path: str | os.PathLike, option: str) -> Path:
    """``path`` as a writable file location, else ``OSError`` naming ``option``.

    Checks that the folder exists and is writable and that ``path`` is not a directory;
    nothing is created.
    """
    target = _resolved(path)
    if str(path) == "" or target.is_dir():
        raise OSError(f"{option} {path}: is a directory, expected a file path")
    folder = target.parent
    if not folder.is_dir():
        raise OSError(f"{option} {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OSError(f"{option} {path}: folder {folder} is not writable")
    if target.exists() and not os.access(target, os.W_OK):
        raise OSError(f"{option} {path}: file is not writable")
    return target


def _new_file_mode(target: Path) -> int:
    if target.exists():
        return stat.S_IMODE(target.stat().st_mode)
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


class AtomicFile:
    """A temporary file beside ``path`` that becomes ``path`` on :meth:`commit`.

    ``tmp`` is the path to write (by this process or a library such as Rerun's file
    sink); :meth:`discard` removes it. ``option`` names the command-line option in error
    messages.
    """

    def __init__(self, path: str | os.PathLike, option: str = "output") -> None:
        self.path = Path(path)
        self.option = option
        self.target = check_output_path(path, option)
        _remove_stale(self.target)
        with _signals_held():
            try:
                fd, tmp = tempfile.mkstemp(
                    prefix=f".{self.target.name}.{os.getpid()}.",
                    suffix=".tmp",
                    dir=self.target.parent,
                )
            except OSError as err:
                raise OSError(
                    f"{option} {path}: cannot create a file there ({err.strerror})"
                ) from None
            os.close(fd)
            self.tmp = Path(tmp)
            PENDING.add(self.tmp)

    def commit(self) -> Path:
        """Give the temporary file its final permissions and rename it over the target."""
        try:
            with open(self.tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.chmod(self.tmp, _new_file_mode(self.target))
            with _signals_held():
                os.replace(self.tmp, self.target)
                PENDING.discard(self.tmp)
        except BaseException as err:
            self.discard()
            if isinstance(err, OSError):
                raise OSError(f"{self.option} {self.path}: write failed ({err.strerror})") from None
            raise
        return self.path

    def discard(self) -> None:
        with _signals_held():
            with contextlib.suppress(FileNotFoundError):
                self.tmp.unlink()
            PENDING.discard(self.tmp)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, option: str = "output") -> Path:
    """Write ``data`` to ``path`` atomically (see the module docstring)."""
    out = AtomicFile(path, option)
    try:
        with open(out.tmp, "wb") as fh:
            fh.write(data)
    except BaseException as err:
        out.discard()
        if isinstance(err, OSError):
            raise OSError(f"{option} {path}: write failed ({err.strerror})") from None
        raise
    return out.commit()


def atomic_write_json(path: str | os.PathLike, obj: Any, option: str = "--json") -> Path:
    """``obj`` as indented JSON (non-finite floats as ``null``), written atomically."""
    text = json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n"
    return atomic_write_bytes(path, text.encode(), option)
