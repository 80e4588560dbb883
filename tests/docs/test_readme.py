"""The docs run as written: every Python block and every smcsim command of the README,
CONTRIBUTING.md and each ``docs/*.md`` page, in a fresh folder.

Commands are taken from ``bash`` blocks (one per line, ``&&`` chains split) and from
inline code spans; templates with placeholders (``SCENARIO``, ``PATH``, ``...``) are
checked against ``--help`` instead. ``pip``/``pytest``/``ruff`` lines are what
``.ci/run`` executes; the benchmark scripts run in the slow suite. A page's commands run
in its order, in one folder (a later one may read an earlier one's file).
"""

from __future__ import annotations

import re
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import ROOT, free_port, read_until

PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]
TEXT = {page.relative_to(ROOT).as_posix(): page.read_text() for page in PAGES}
DOCS = "\n".join(TEXT.values())  # every page, in order
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
PLACEHOLDER = re.compile(r"\b[A-Z]{2,}\b|\.\.\.|\[")
CLI_PAGE = TEXT["docs/cli.md"]  # the synopsis


def blocks(lang: str, text: str = DOCS) -> list[str]:
    return [body for kind, body in FENCE.findall(text) if kind == lang]


def shell_commands() -> list[str]:
    """Every command line of the bash blocks, ``&&`` chains split, comments dropped."""
    out = []
    for body in blocks("bash"):
        for line in body.splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()
            if line and not line.startswith("#"):
                out += [part.strip() for part in line.split("&&")]
    return out


def inline_commands() -> list[str]:
    prose = FENCE.sub("", DOCS)
    return [c for c in re.findall(r"`(smcsim [^`]+)`", prose)]


def smcsim_commands() -> list[str]:
    found = [c for c in shell_commands() + inline_commands() if c.startswith("smcsim ")]
    found = [c for c in found if c not in ("smcsim run", "smcsim compare")]  # names in prose
    runnable = [c for c in found if not PLACEHOLDER.search(c.replace("smcsim ", "", 1))]
    return list(dict.fromkeys(runnable))


def run_cli(cmd: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "smcsim.cli", *shlex.split(cmd)[1:]]
    return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_the_readme_has_blocks_and_commands_to_check():
    assert len(blocks("python")) >= 3
    assert len(smcsim_commands()) >= 8
    assert any("--serve" in c for c in smcsim_commands())


@pytest.mark.parametrize("index", range(len(blocks("python"))))
def test_python_block_runs_as_written(index, tmp_path):
    code = blocks("python")[index]
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def _serve(cmd: str, cwd: Path) -> None:
    """A ``--serve`` command runs until Ctrl-C: wait for its address, then interrupt it.

    It runs on free ports (the suite holds the default ones: ``conftest.py``)."""
    grpc, web = free_port(), free_port()
    ports = ["--port", str(grpc), "--web-port", str(web)]
    argv = [sys.executable, "-m", "smcsim.cli", *shlex.split(cmd)[1:], *ports]
    proc = subprocess.Popen(
        argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        read_until(proc, f"serving the Rerun web viewer at http://127.0.0.1:{web}/")
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 130  # Ctrl-C, the documented way out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """One folder for the docs' commands, run in order: a later one may read an earlier
    one's file (``--gains tuned.json``)."""
    return tmp_path_factory.mktemp("readme")


# commands that take minutes (a tuning run at the paper's budget on the MuJoCo cart-pole)
SLOW = ("smcsim tune cartpole", "smcsim benchmark")


@pytest.mark.parametrize(
    "cmd",
    [
        # an inline command may be wrapped over lines: compare its words
        pytest.param(c, marks=pytest.mark.slow) if " ".join(c.split()).startswith(SLOW) else c
        for c in smcsim_commands()
    ],
)
def test_smcsim_command_runs_as_written(cmd, workdir):
    tmp_path = workdir
    if "--serve" in cmd:
        _serve(cmd, tmp_path)
        return
    proc = run_cli(cmd, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    for target in re.findall(r"--(?:json|rrd|checkpoint) (\S+)", cmd):
        assert (tmp_path / target).is_file(), f"{cmd} did not write {target}"
    assert not list(tmp_path.glob(".*.tmp")) and not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_the_readme_is_a_front_page():
    readme = TEXT["README.md"]
    assert len(readme.splitlines()) <= 200
    for page in PAGES[1:]:
        assert page.relative_to(ROOT).as_posix() in readme, f"the README does not map {page}"


def test_every_option_of_the_synopsis_exists():
    synopsis = "\n".join(blocks("text", CLI_PAGE))
    for command in ("list", "run", "compare", "tune", "robust", "benchmark"):
        helptext = run_cli(f"smcsim {command} --help", ROOT).stdout
        lines = [ln for ln in synopsis.splitlines() if ln.startswith(f"smcsim {command}")]
        assert lines, command
        start = synopsis.index(lines[0])
        end = synopsis.find("\nsmcsim ", start + 1)
        chunk = synopsis[start : end if end > 0 else None]
        for option in re.findall(r"--[a-z][a-z-]*", chunk):
            assert option in helptext, f"smcsim {command} has no {option}"


def test_install_and_test_lines_are_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text()
    others = [c for c in shell_commands() if not c.startswith(("smcsim ", "python benchmarks/"))]
    for cmd in others:
        word = cmd.split()[0]
        assert word in ("pip", "pytest", "ruff"), f"unchecked command in the docs: {cmd}"
    assert "pip install --quiet -e '.[test]'" in ci and "\npytest" in ci
    assert "ruff check ." in ci and "ruff format --check ." in ci


def benchmark_commands() -> list[str]:
    return [c for c in shell_commands() if c.startswith("python benchmarks/")]


def test_benchmark_scripts_named_in_the_readme_exist():
    assert benchmark_commands()
    for cmd in benchmark_commands():
        assert (ROOT / shlex.split(cmd)[1]).is_file(), cmd


@pytest.mark.slow
@pytest.mark.parametrize("cmd", benchmark_commands())
def test_benchmark_runs_as_written(cmd, tmp_path):
    words = shlex.split(cmd)[1:]
    argv = [sys.executable, str(ROOT / words[0]), *words[1:]]  # files it writes land in tmp
    proc = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=7200)
    assert proc.returncode == 0, proc.stderr
