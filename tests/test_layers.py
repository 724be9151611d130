"""The package's layers, read from its source: every import of a coop_pin module points down.

Order (docs/architecture.md): kernels < model < dynamics < sim < control < analysis | robust | estimation | optimal <
experiments < interop < viz < cli. The four packages in the middle are siblings and do not
import each other. Imports inside functions count like those at the top of a module; only
``__init__.py`` files may re-export, and only from their own package or below.
"""

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "coop_pin"
RANK = {"kernels": 0, "model": 1, "dynamics": 2, "sim": 3, "control": 4, "analysis": 5, "robust": 5,
        "estimation": 5, "optimal": 5, "experiments": 6, "interop": 7, "viz": 8, "cli": 9}
TOP_LEVEL = {"__init__.py", "__main__.py"}         # the package's only top-level modules
DATA = "scenarios"                                    # a link to robots/: the shipped scenario files, no code


TOP = "coop_pin (the package top, which re-exports from every layer)"
RANK[TOP] = max(RANK.values()) + 1


def layer_of(module: str) -> str:
    """``coop_pin.dynamics.gauss`` -> ``dynamics``; ``coop_pin.load_scenario`` -> :data:`TOP`."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in RANK else TOP


def module_of(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path):
    """``(line, module)`` for every coop_pin import in ``path``, relative ones resolved."""
    package = module_of(path) if path.name == "__init__.py" else module_of(path).rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            names = [base + "." + a.name if base == "coop_pin" else base for a in node.names]
        else:
            continue
        for name in names:
            if name == "coop_pin" or name.startswith("coop_pin."):
                yield node.lineno, name


def sources():
    return sorted(p for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE)


def test_the_package_top_holds_only_init_and_main():
    assert sorted(p.name for p in PACKAGE.glob("*.py")) == sorted(TOP_LEVEL)
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name not in ("__pycache__", DATA)}
    assert folders == set(RANK) - {TOP}
    assert not list((PACKAGE / DATA).glob("*.py")), f"{DATA}/ holds data (the shipped robots/*.toml), not code"


@pytest.mark.parametrize("path", sources(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down(path):
    own = layer_of(module_of(path))
    upward = [f"line {line}: {name} ({layer_of(name)}, rank {RANK[layer_of(name)]})"
              for line, name in imported_modules(path)
              if layer_of(name) != own and RANK[layer_of(name)] >= RANK[own]]
    assert not upward, f"{path.relative_to(PACKAGE)} ({own}, rank {RANK[own]}) imports upward or sideways: {upward}"


def test_the_checker_sees_upward_and_relative_imports(tmp_path):
    """The parser resolves relative imports and finds imports inside functions."""
    pkg = tmp_path / "coop_pin" / "model"
    pkg.mkdir(parents=True)
    probe = pkg / "probe.py"
    probe.write_text("def f():\n    from ..sim import simulator\n    import coop_pin.viz.scene\n"
                     "from coop_pin import load_scenario\n")
    global PACKAGE
    saved, PACKAGE = PACKAGE, tmp_path / "coop_pin"
    try:
        found = [name for _, name in sorted(imported_modules(probe))]
    finally:
        PACKAGE = saved
    assert found == ["coop_pin.sim", "coop_pin.viz.scene", "coop_pin.load_scenario"]
    assert [layer_of(name) for name in found] == ["sim", "viz", TOP]


BOTTOM_IMPORTS = set(sys.stdlib_module_names) | {"__future__", "numpy", "pinocchio"}


def test_the_bottom_layer_imports_only_the_standard_library_numpy_and_pinocchio():
    """``coop_pin.kernels`` sits below ``model``: besides its own extension, nothing of coop_pin or beyond."""
    found = set()
    for path in (PACKAGE / "kernels").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module != "coop_pin.kernels":
                found.add((node.module or "").split(".")[0])
    assert found <= BOTTOM_IMPORTS, f"coop_pin.kernels imports {sorted(found - BOTTOM_IMPORTS)}"
