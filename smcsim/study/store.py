"""A study's CSV: one row per (controller, sample), rewritten atomically after each chunk,
and read back to resume.

Beside ``PATH`` the study's definition is kept as ``PATH.study.json``; ``--resume``
refuses a CSV written by another study. Floats are written with ``repr`` so that a
resumed study reads back exactly what it wrote.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from smcsim.io import atomic_write_bytes, atomic_write_json

__all__ = ["cell_text", "read_rows", "sidecar", "write_rows"]

LEADING = ("sample", "controller", "cell")


def sidecar(path: str | Path) -> Path:
    return Path(f"{path}.study.json")


def cell_text(value: Any) -> str:
    """One CSV cell: ``""`` for none, ``true``/``false``, ``repr`` of a float."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def _value(text: str) -> Any:
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def columns_of(rows: Sequence[dict[str, Any]]) -> list[str]:
    names = list(LEADING)
    for row in rows:
        names += [k for k in row if k not in names]
    return names


def write_rows(path: str | Path, rows: Sequence[dict[str, Any]]) -> None:
    """All ``rows`` to ``path`` at once (temporary file, then rename)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    names = columns_of(rows)
    writer.writerow(names)
    for row in rows:
        writer.writerow([cell_text(row.get(k)) for k in names])
    atomic_write_bytes(path, buf.getvalue().encode())


def write_definition(path: str | Path, definition: dict[str, Any]) -> None:
    atomic_write_json(sidecar(path), {"study": definition})


def read_rows(path: str | Path, definition: dict[str, Any]) -> list[dict[str, Any]]:
    """The rows of an earlier run of the same study (``ValueError`` if it was another)."""
    meta = sidecar(path)
    if not Path(path).exists() or not meta.exists():
        return []
    try:
        saved = json.loads(meta.read_text())["study"]
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"--resume: cannot read {meta} ({err})") from None
    if saved != json.loads(json.dumps(definition)):
        diff = sorted(k for k in set(saved) | set(definition) if saved.get(k) != definition.get(k))
        raise ValueError(
            f"--resume: {path} holds another study (differs in {', '.join(diff)}); "
            "use another --csv or drop --resume"
        )
    with open(path, newline="") as fh:
        return [{k: _value(v) for k, v in row.items()} for row in csv.DictReader(fh)]
