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

__all__ = ["cell_text", "read_rows", "sidecar", "write_definition", "write_rows"]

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


def read_rows(path: str | Path, definition: dict[str, Any]) -> list[dict[str, Any]] | None:
    """The rows of an earlier run of the same study; ``None`` where ``path`` does not exist
    yet (a resume that starts fresh).

    ``ValueError`` naming the file, and nothing changed, where ``path`` exists but is not
    this study's CSV: no ``PATH.study.json`` beside it, a definition of another study, or
    a file that is not a study's CSV.
    """
    meta = sidecar(path)
    if not Path(path).exists():
        return None
    if not meta.exists():
        raise ValueError(
            f"--resume: {path} has no {meta.name} beside it, so it is not the CSV of a study "
            "(nothing was changed); use another --csv or drop --resume"
        )
    try:
        saved = json.loads(meta.read_text())["study"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"--resume: cannot read {meta} ({err}); nothing was changed") from None
    if not isinstance(saved, dict):
        raise ValueError(f"--resume: {meta} holds no study definition; nothing was changed")
    if saved != json.loads(json.dumps(definition)):
        diff = sorted(k for k in set(saved) | set(definition) if saved.get(k) != definition.get(k))
        raise ValueError(
            f"--resume: {path} holds another study (differs in {', '.join(diff)}); "
            "use another --csv or drop --resume"
        )
    try:
        with open(path, newline="") as fh:
            reader = csv.DictReader(fh)
            if tuple(reader.fieldnames or ())[: len(LEADING)] != LEADING:
                raise ValueError(f"its header is not {', '.join(LEADING)}, ...")
            rows = [{k: _value(v) for k, v in row.items()} for row in reader]
    except (OSError, UnicodeDecodeError, csv.Error, ValueError) as err:
        raise ValueError(
            f"--resume: {path} is not a study's CSV ({err}); nothing was changed"
        ) from None
    if any(not isinstance(r["sample"], int) or r["controller"] is None for r in rows):
        raise ValueError(f"--resume: {path} has rows without a sample or controller")
    return rows
