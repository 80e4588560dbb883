"""The layout: one package path, benchmarks that import no test module, and every module
importing only its layer or below (the drawing of docs/architecture.md)."""

from __future__ import annotations

import ast
import subprocess
import sys

from helpers import ROOT

import smcsim


def test_the_package_path_is_not_extended():
    code = (
        "import importlib.util, smcsim\n"
        "for name in ('smcsim.tests', 'smcsim.benchmarks', 'smcsim.smcsim'):\n"
        "    assert importlib.util.find_spec(name) is None, name\n"
        "import smcsim.viz, smcsim.tuning, smcsim.models\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert len(smcsim.__path__) == 1


def test_benchmarks_import_no_test_module():
    for path in (ROOT / "benchmarks").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr == "path":
                assert getattr(node.value, "id", None) != "sys", f"{path.name} edits sys.path"
            if isinstance(node, ast.ImportFrom | ast.Import):
                names = (
                    [node.module]
                    if isinstance(node, ast.ImportFrom)
                    else [a.name for a in node.names]
                )
                assert not any(n and n.split(".")[0] in ("tests", "cartpoles") for n in names)


# the layer drawing of docs/architecture.md, top to bottom: a module imports only its row
# or those below
LAYERS = [
    ["_entry", "__main__"],
    ["cli"],
    ["tuning", "study", "viz", "adapters.gym"],
    ["adapters"],
    ["scenarios"],
    ["sim.engine"],
    ["sim.spec", "sim.fused", "sim.loops"],
    ["sim.metrics", "sim.disturbances", "sim.references", "sim.sums"],
    [
        "control.swingup",
        "control.planning",
        "control.prediction",
        "control.lqr",
        "control.controllers",
        "control.laws",
    ],
    ["plants.mujoco_cartpole", "plants.twin", "plants.mjcf", "plants.mujoco_fields", "models"],
    ["plants.tank", "plants.vdp"],
    ["plants.cartpole", "plants.base", "plants.mjlog"],
    ["kernels"],
    ["result", "io", "network", "_validate", "processes", "interrupt", "threads"],
]


def _layer(module: str) -> int:
    for depth, row in enumerate(LAYERS):
        if any(module == name or module.startswith(name + ".") for name in row):
            return depth
    raise AssertionError(f"smcsim.{module} is not in the layer drawing (docs/architecture.md)")


# where each package of smcsim lives in the checkout (pyproject's package-dir)
FOLDERS = {
    "": ROOT / "smcsim",
    "tuning": ROOT / "tuning",
    "viz": ROOT / "viz",
    "models": ROOT / "models",
}


def _modules():
    """``(module name below smcsim, path)`` of every module of the installed package."""
    for prefix, folder in FOLDERS.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("")
            parts = [prefix, *(p for p in rel.parts if p != "__init__")]
            yield ".".join(p for p in parts if p), path


def _is_package(dotted: str) -> bool:
    """Whether ``smcsim.X.Y`` names a package (a folder) rather than a module."""
    parts = dotted.removeprefix("smcsim.").split(".")
    folder = FOLDERS[parts[0]] if parts[0] in FOLDERS else FOLDERS[""] / parts[0]
    return folder.joinpath(*parts[1:]).is_dir()


def test_each_module_imports_only_its_layer_or_below():
    checked = set()
    for module, path in _modules():
        if module in ("", "plants", "scenarios", "study", "tuning", "viz", "models"):
            continue  # the package roots re-export their modules
        if module in ("sim", "control", "adapters"):
            continue  # the wings' roots import nothing (test_wing_roots_import_nothing)
        checked.add(module.split(".")[0])
        here = _layer(module)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module == "smcsim":
                names = [f"smcsim.{a.name}" for a in node.names if not a.name.startswith("__")]
            elif (
                isinstance(node, ast.ImportFrom)
                and node.module
                and node.module.startswith("smcsim.")
                and _is_package(node.module)
            ):
                # modules of a subpackage: each in its own row
                names = [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                if name.startswith("smcsim."):
                    target = name.removeprefix("smcsim.")
                    assert _layer(target) >= here, f"smcsim.{module} imports {name} (above it)"
    assert {"tuning", "viz", "models", "cli", "sim", "control", "adapters"} <= checked


def test_wing_roots_import_nothing():
    """``smcsim.sim``, ``smcsim.control`` and ``smcsim.adapters`` hold their modules by
    name: importing one module of a wing must not load the rest of it (nor, through the
    simulation core, the plants and laws below)."""
    for wing in ("sim", "control", "adapters"):
        tree = ast.parse((ROOT / "smcsim" / wing / "__init__.py").read_text())
        imports = [n for n in ast.walk(tree) if isinstance(n, ast.Import | ast.ImportFrom)]
        assert not imports, f"smcsim/{wing}/__init__.py imports {ast.unparse(imports[0])}"
