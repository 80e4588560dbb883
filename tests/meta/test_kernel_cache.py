"""The compiled code's disk cache is exact across the kernels' modules: a change in one
module recompiles the functions of the others that call it (numba's own cache keeps
their old code), and an unchanged package loads from the cache."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numba
import pytest

import smcsim.kernels
from smcsim.kernels import _cache

LEAF = "{decorator}\ndef leaf():\n    return {value}\n"
TOP = "{imports}\nfrom pkg.leaf import leaf\n\n\n{decorator}\ndef top():\n    return leaf()\n"
ASK = "from pkg.top import top; print(top(), sum(top.stats.cache_hits.values()))"


def _package(root: Path, imports: str, decorator: str, value: int) -> None:
    pkg = root / "pkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "leaf.py").write_text(imports + "\n\n" + LEAF.format(decorator=decorator, value=value))
    (pkg / "top.py").write_text(TOP.format(imports=imports, decorator=decorator))


def _ask(root: Path) -> tuple[int, int]:
    """``(top(), cache hits)`` in a fresh process."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = os.pathsep.join([str(root), *sys.path])
    proc = subprocess.run(
        [sys.executable, "-c", ASK], capture_output=True, text=True, cwd=root, env=env
    )
    assert proc.returncode == 0, proc.stderr
    value, hits = proc.stdout.split()
    return int(value), int(hits)


@pytest.mark.parametrize(
    "imports, decorator, exact",
    [
        ("from smcsim.kernels._cache import jit", "@jit()", True),
        ("import numba", "@numba.njit(cache=True)", False),  # numba's own: the stale case
    ],
    ids=["package-stamped", "numba-njit"],
)
def test_a_change_in_one_module_recompiles_its_callers(tmp_path, imports, decorator, exact):
    _package(tmp_path, imports, decorator, 1)
    assert _ask(tmp_path) == (1, 0)  # compiled
    assert _ask(tmp_path) == (1, 1)  # loaded from the cache
    _package(tmp_path, imports, decorator, 2)  # only leaf.py changes
    value, hits = _ask(tmp_path)
    if exact:
        assert (value, hits) == (2, 0)
    else:
        assert (value, hits) == (1, 1)  # the old code, from the cache


def test_the_stamp_covers_every_module_of_the_package_and_its_dependencies(tmp_path):
    folder = Path(smcsim.kernels.__file__).parent
    copy = tmp_path / "kernels"
    copy.mkdir()
    for path in folder.glob("*.py"):
        (copy / path.name).write_bytes(path.read_bytes())
    stamps = {_cache.package_stamp(copy)}
    for path in sorted(copy.glob("*.py")):
        path.write_bytes(path.read_bytes() + b"\n# changed\n")
        _cache.package_stamp.cache_clear()
        stamps.add(_cache.package_stamp(copy))
    assert len(stamps) == 1 + len(list(folder.glob("*.py")))
    assert [p.name for p in _cache.DEPENDS] == ["result.py"]


def test_every_compiled_function_of_smcsim_carries_the_package_stamp():
    modules = [m for name, m in sorted(sys.modules.items()) if name.startswith("smcsim.kernels.")]
    dispatchers = [
        value
        for module in modules
        for value in vars(module).values()
        if isinstance(value, numba.core.registry.CPUDispatcher)
        and value.py_func.__module__ == module.__name__
    ]
    assert len(dispatchers) >= 30
    for dispatcher in dispatchers:
        assert isinstance(dispatcher._cache, _cache.PackageCache), dispatcher.py_func.__name__
    # and nothing of smcsim compiles around it
    root = Path(smcsim.kernels.__file__).parents[1]
    for path in root.rglob("*.py"):
        if path.name != "_cache.py":
            assert "njit(" not in path.read_text(), path


def test_jit_refuses_a_cache_option():
    with pytest.raises(TypeError, match="cache is not an option"):
        _cache.jit(cache=False)
