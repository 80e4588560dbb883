"""The docs cite tests that exist: every ``test_...`` name in README.md and docs/*.md is a
test function of the suite, so a renamed or removed test cannot leave a claim unbacked."""

from __future__ import annotations

import re

from helpers import ROOT

PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]


def _defined() -> set[str]:
    names = set()
    for path in (ROOT / "tests").rglob("test_*.py"):
        names |= set(re.findall(r"^(?:async )?def (test_\w+)", path.read_text(), re.M))
    return names


def test_every_cited_test_exists():
    defined = _defined()
    cited = {
        (page.name, name)
        for page in PAGES
        for name in re.findall(r"(?<![\w/])(test_\w+)(?!\.py)", page.read_text())
        if not name.startswith(("test_utils",))
    }
    assert len(cited) > 20
    missing = sorted((page, name) for page, name in cited if name not in defined)
    assert not missing, missing


def test_every_cited_test_file_exists():
    for page in PAGES:
        for name in re.findall(r"tests/([\w/]+\.py)", page.read_text()):
            assert (ROOT / "tests" / name).is_file(), (page.name, name)
