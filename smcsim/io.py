"""Result files that are whole or absent.

Every file smcsim writes (``--json``, ``--rrd``, CSV chunks, checkpoints) is written to a
temporary file in the target's folder and renamed over the target only once complete,
so an error or Ctrl-C leaves either the previous file or none, never a partial one. A
symlink is written through (its target is replaced, the link stays), and a new file gets
the permissions a plain ``open()`` would give it (``0666`` less the umask); a file that
already exists keeps its mode.

:func:`check_output_path` is called for every output option before any simulation
starts, so a missing folder or a directory given as a file is a one-line error naming
the option, not a failure after minutes of work.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

__all__ = [
    "AtomicFile",
    "atomic_write_bytes",
    "atomic_write_json",
    "check_output_path",
    "to_jsonable",
]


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
        try:
            fd, tmp = tempfile.mkstemp(
                prefix=f".{self.target.name}.", suffix=".tmp", dir=self.target.parent
            )
        except OSError as err:
            raise OSError(f"{option} {path}: cannot create a file there ({err.strerror})") from None
        os.close(fd)
        self.tmp = Path(tmp)

    def commit(self) -> Path:
        """Give the temporary file its final permissions and rename it over the target."""
        try:
            with open(self.tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.chmod(self.tmp, _new_file_mode(self.target))
            os.replace(self.tmp, self.target)
        except OSError as err:
            self.discard()
            raise OSError(f"{self.option} {self.path}: write failed ({err.strerror})") from None
        return self.path

    def discard(self) -> None:
        try:
            self.tmp.unlink()
        except FileNotFoundError:
            pass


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
