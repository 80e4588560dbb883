"""The result tables of the docs are the rendering of the benchmarks' JSON files: a table
typed by hand, or a JSON re-measured and not rendered, fails the check."""

from __future__ import annotations

import shutil
import subprocess
import sys

from helpers import ROOT

RENDER = ROOT / "benchmarks" / "render_results.py"


def _check(docs) -> subprocess.CompletedProcess:
    argv = [sys.executable, str(RENDER), "--check", "--docs", str(docs)]
    return subprocess.run(argv, capture_output=True, text=True, timeout=60)


def test_the_committed_tables_are_their_json_rendered():
    proc = _check(ROOT / "docs")
    assert proc.returncode == 0, proc.stderr
    pages = "".join(p.read_text() for p in (ROOT / "docs").glob("*.md"))
    assert "<!-- results: " in pages  # there is something to check


def test_a_table_edited_by_hand_fails_the_check_and_rendering_mends_it(tmp_path):
    docs = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", docs)
    page = docs / "results.md"
    text = page.read_text()
    start = text.index("<!-- results: bench_engine/ratios -->")
    edited = text[:start] + text[start:].replace("| ≥ 0.8 |", "| ≥ 0.5 |", 1)
    assert edited != text
    page.write_text(edited)
    proc = _check(docs)
    assert proc.returncode == 1 and "results.md: bench_engine/ratios" in proc.stderr
    argv = [sys.executable, str(RENDER), "--docs", str(docs)]
    assert subprocess.run(argv, capture_output=True, timeout=60).returncode == 0
    assert page.read_text() == text
    assert _check(docs).returncode == 0


def test_a_number_in_prose_edited_by_hand_fails_the_check(tmp_path):
    docs = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", docs)
    page = docs / "robustness.md"
    text = page.read_text()
    marker = (
        "<!-- value: robust_findings/cartpole-balance.pid-smc.d-10-sin-t-pole-mass.holds_to -->"
    )
    start = text.index(marker) + len(marker)
    end = text.index("<!-- /value -->", start)
    assert text[start:end]  # the rendered value is there
    page.write_text(text[:start] + "+99.0 %" + text[end:])
    proc = _check(docs)
    assert proc.returncode == 1
    assert "robustness.md: robust_findings/cartpole-balance.pid-smc" in proc.stderr
    argv = [sys.executable, str(RENDER), "--docs", str(docs)]
    assert subprocess.run(argv, capture_output=True, timeout=60).returncode == 0
    assert page.read_text() == text
