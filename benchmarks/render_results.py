"""Render the docs' result tables from the benchmarks' JSON files, or check them.

A benchmark run with ``--json docs/results/NAME.json`` writes its figures there: the
command that made them and its tables, each ``{"columns": [...], "rows": [[...], ...]}``
of cells the benchmark has formatted. A page of ``docs/``, or the README beside that
folder, marks where a table goes:

    <!-- results: NAME/TABLE -->
    (the rendered table)
    <!-- /results -->

A number quoted in prose is marked the same way, inline, and comes from the file's
``values`` (``{"KEY": "text"}``), in a paragraph that names the command:

    ... a swing-up of <!-- value: NAME/KEY -->1.44 s<!-- /value --> ...

``python benchmarks/render_results.py`` rewrites every marked block and value from its JSON;
``--check`` writes nothing and exits 1, naming each block that differs from the rendering
of its JSON (a table typed by hand, or a JSON re-measured and not rendered). A test runs
the check.

Usage: ``python benchmarks/render_results.py [--check]``
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent / "docs"
BLOCK = re.compile(
    r"(<!-- results: (?P<file>[\w-]+)/(?P<table>[\w-]+) -->\n)(?P<body>.*?)(<!-- /results -->)",
    re.S,
)


VALUE = re.compile(
    r"(<!-- value: (?P<file>[\w-]+)/(?P<table>[\w.-]+) -->)(?P<body>[^<\n]*)(<!-- /value -->)"
)


def render(data: dict, table: str) -> str:
    """One table of a results file as Markdown, with the command that measured it."""
    spec = data["tables"][table]
    columns, rows = spec["columns"], spec["rows"]
    lines = [
        "| " + " | ".join(columns) + " |",
        "|" + "---|" * len(columns),
        *("| " + " | ".join(str(c) for c in row) + " |" for row in rows),
        "",
        f"Measured by `{data['command']}`.",
        "",
    ]
    return "\n".join(lines)


def blocks(page: str, results: Path):
    """``(match, rendered)`` of every marked table and value of a page, in page order
    (JSON files in ``results``)."""
    matches = sorted([*BLOCK.finditer(page), *VALUE.finditer(page)], key=lambda m: m.start())
    for match in matches:
        path = results / f"{match['file']}.json"
        try:
            data = json.loads(path.read_text())
            if match.re is VALUE:
                rendered = str(data["values"][match["table"]])
            else:
                rendered = render(data, match["table"])
        except (OSError, ValueError, KeyError) as err:
            why = f"render_results: {path.name}, {match['table']}: {err}"
            raise SystemExit(why) from None
        yield match, rendered


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check; write nothing")
    parser.add_argument(
        "--docs",
        type=Path,
        default=DOCS,
        help="the docs folder, README.md beside it (default: ours)",
    )
    args = parser.parse_args()
    stale = []
    readme = args.docs.parent / "README.md"
    for page in sorted(args.docs.glob("*.md")) + ([readme] if readme.exists() else []):
        text = page.read_text()
        out, last = [], 0
        for match, rendered in blocks(text, args.docs / "results"):
            if match["body"] != rendered:
                stale.append(f"{page.name}: {match['file']}/{match['table']}")
            out += [text[last : match.start("body")], rendered]
            last = match.end("body")
        new = "".join(out) + text[last:]
        if not args.check and new != text:
            page.write_text(new)
    if args.check and stale:
        print("stale result tables (run python benchmarks/render_results.py):", file=sys.stderr)
        for name in stale:
            print(f"  {name}", file=sys.stderr)
        return 1
    if not args.check:
        for name in stale:
            print(f"rendered {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
