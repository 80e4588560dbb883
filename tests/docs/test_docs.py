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


def _synopses() -> dict[str, str]:
    """docs/cli.md's synopsis block, per command."""
    block = (ROOT / "docs" / "cli.md").read_text().split("```text", 1)[1].split("```", 1)[0]
    out: dict[str, str] = {}
    command = None
    for line in block.splitlines():
        start = re.match(r"smcsim (\w+)", line)
        if start:
            command = start.group(1)
            out[command] = ""
        if command:
            out[command] += line + "\n"
    return out


def test_the_cli_synopses_name_every_option_of_every_command():
    from smcsim.cli import build_parser

    parser = build_parser()
    (commands,) = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    synopses = _synopses()
    assert set(commands.choices) <= set(synopses), set(commands.choices) - set(synopses)
    missing = [
        (name, option)
        for name, sub in commands.choices.items()
        for action in sub._actions
        for option in action.option_strings
        if option.startswith("--") and option != "--help"
        if not re.search(re.escape(option) + r"(?![\w-])", synopses[name])
    ]
    assert not missing, f"options missing from docs/cli.md's synopses: {missing}"


def _api_signatures() -> list[tuple[str, str]]:
    """Each ``- `smcsim.NAME(...)``` that opens a bullet of docs/api.md: (name, arguments)."""
    text = (ROOT / "docs" / "api.md").read_text()
    return re.findall(r"^- `(smcsim(?:\.\w+)+)\(([^)]*)\)`", text, re.M | re.S)


def _resolve(name: str):
    import importlib

    module, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(module), attr)


def test_the_api_signatures_are_the_functions_own():
    import inspect

    documented = _api_signatures()
    assert {n for n, _ in documented} >= {"smcsim.make_policy", "smcsim.run_policy"}
    for name, text in documented:
        params = inspect.signature(_resolve(name)).parameters
        shown = [p.strip() for p in " ".join(text.split()).split(",") if p.strip() != "*"]
        names = [p.partition("=")[0] for p in shown]
        assert names == list(params), (name, names, list(params))
        for item in shown:
            key, has_default, value = item.partition("=")
            param = params[key]
            required = param.default is inspect.Parameter.empty
            assert bool(has_default) != required, (
                f"{name}: {key} shown {'without' if has_default == '' else 'with'} a default"
            )
            if has_default:
                assert value == repr(param.default).replace("'", '"'), (name, key, value)
        keyword_only = [k for k, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY]
        if keyword_only:
            marks = [p.strip() for p in text.split(",")]
            assert "*" in marks, f"{name}: the keyword-only marker * is missing"


def test_contributing_lists_every_benchmark_script():
    listed = (ROOT / "CONTRIBUTING.md").read_text()
    scripts = sorted(p.name for p in (ROOT / "benchmarks").glob("*.py"))
    missing = [name for name in scripts if f"benchmarks/{name}" not in listed]
    assert not missing, f"benchmark scripts CONTRIBUTING.md does not list: {missing}"


def test_architecture_names_every_command_module():
    page = (ROOT / "docs" / "architecture.md").read_text()
    commands = ("run", "tune", "robust", "benchmark")
    for name in commands:
        assert (ROOT / "smcsim" / "cli" / f"{name}.py").is_file()
        assert f"`{name}`" in page, f"docs/architecture.md does not name cli/{name}.py"
