"""Every sentence of the benchmark's verdict is checked against the JSON it is written from.

The figures a sentence quotes are rendered from the JSON (``benchmarks/render_results.py
--check``); what it says about them (which law leads, what is higher, what holds on every
law) is a ``<!-- check: FILE: EXPRESSION -->`` beside it, an expression over that file's
figures which this test evaluates. A sentence of the verdict without a check fails, and so
does a check that is false.
"""

from __future__ import annotations

import json
import re

import pytest
from helpers import ROOT

DOCS = ROOT / "docs"
CHECK = re.compile(r"<!-- check: (?P<file>[\w-]+): (?P<expr>.*?) -->")
MARKER = re.compile(r"<!--.*?-->", re.S)


def _section(page: str, title: str) -> str:
    start = page.index(f"## {title}\n")
    end = page.find("\n## ", start + 1)
    return page[start + len(title) + 4 : end if end > 0 else None]


def _sentences(text: str) -> list[str]:
    """The section's sentences, markers kept, split where a sentence ends outside a marker
    and inline code."""
    out, current, i = [], "", 0
    while i < len(text):
        if text.startswith("<!--", i):
            j = text.index("-->", i) + 3
            current += text[i:j]
            i = j
            continue
        if text[i] == "`":
            j = text.index("`", i + 1) + 1
            current += text[i:j]
            i = j
            continue
        current += text[i]
        ends = text[i] in ".!?" and (i + 1 == len(text) or text[i + 1] in " \n")
        if ends and not re.search(r"(e\.g|i\.e|vs)\.$", current):
            # a check may follow the full stop: keep it with its sentence
            rest = text[i + 1 :]
            trailing = re.match(r"(\s*<!-- check:.*?-->)+", rest)
            if trailing:
                current += trailing.group(0)
                i += len(trailing.group(0))
            out.append(current.strip())
            current = ""
        i += 1
    if current.strip():
        out.append(current.strip())
    return [s for s in out if MARKER.sub("", s).strip()]


def _number(text: str):
    text = text.strip()
    try:
        return float(text.rstrip(" %s").replace("N", "").strip())
    except ValueError:
        return text


class Figures:
    """A benchmark JSON's figures for a check: ``v(KEY)`` (a number where the text is one),
    ``laws``, ``budget``, ``by(METRIC)``: the laws in order of a figure, lowest first;
    ``other(NAME)``, another file's figures."""

    def __init__(self, data: dict) -> None:
        self.data = data

    def v(self, key: str):
        return _number(self.data["values"][key])

    @property
    def laws(self) -> list[str]:
        return [law.replace("/", "-") for law in self.data["laws"]]

    @property
    def budget(self) -> dict:
        return self.data["budget"]

    def by(self, metric: str, laws: list[str] | None = None) -> list[str]:
        """``metric`` such as ``nominal.ise``: the laws ordered by ``LAW.metric``."""
        laws = self.laws if laws is None else laws

        def key(law: str):
            x = self.v(f"{law}.{metric}")
            return (0, x) if isinstance(x, float) else (1, 0.0)  # "–" (failed) last

        return sorted(laws, key=key)


def _checks(page: str, title: str):
    sentences = _sentences(_section(page, title))
    assert sentences, title
    for sentence in sentences:
        found = list(CHECK.finditer(sentence))
        yield sentence, found


def test_every_verdict_sentence_carries_a_check_and_every_check_holds():
    page = (DOCS / "benchmark.md").read_text()
    cache: dict[str, Figures] = {}

    def figures(name: str) -> Figures:
        if name not in cache:
            cache[name] = Figures(json.loads((DOCS / "results" / f"{name}.json").read_text()))
        return cache[name]

    unchecked, false = [], []
    for sentence, checks in _checks(page, "Verdict"):
        if not checks:
            unchecked.append(MARKER.sub("…", sentence)[:120])
        for check in checks:
            f = figures(check["file"])
            namespace = {"v": f.v, "laws": f.laws, "budget": f.budget, "by": f.by}
            namespace["other"] = figures  # another benchmark's figures: other(NAME).v(KEY)
            allowed = {"all": all, "any": any, "abs": abs, "len": len, "sorted": sorted}
            try:
                # one namespace: a comprehension in the check sees v, laws and by
                holds = eval(check["expr"], {"__builtins__": allowed, **namespace})
            except (KeyError, TypeError, NameError) as err:
                holds = f"cannot be evaluated ({err!r})"
            if holds is not True:
                false.append(f"{check['file']}: {check['expr']}: {holds}")
    assert not unchecked, "verdict sentences without a check:\n" + "\n".join(unchecked)
    assert not false, "checks that do not hold:\n" + "\n".join(false)


def test_a_false_check_and_an_unchecked_sentence_are_caught():
    text = (
        "## Verdict\n\nThe LQR leads. <!-- check: benchmark-vdp-track: by('nominal.ise')[0] "
        "== 'nobody' -->\nAnd this one says nothing checked.\n\n## Next\n"
    )
    pairs = list(_checks(text, "Verdict"))
    assert [len(c) for _, c in pairs] == [1, 0]
    f = Figures(json.loads((DOCS / "results" / "benchmark-vdp-track.json").read_text()))
    expr = pairs[0][1][0]["expr"]
    assert eval(expr, {}, {"by": f.by}) is False


@pytest.mark.parametrize(
    ("text", "count"),
    [
        ("One. Two `a. b` three. <!-- check: x: 1 -->", 2),
        ("A 0.5 s run (e.g. this). Next.", 2),
        ("Held <!-- value: a/b -->98.0 %<!-- /value -->. Then.", 2),
    ],
)
def test_sentences_split_where_they_end(text, count):
    assert len(_sentences(text)) == count
