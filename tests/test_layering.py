"""Imports run one way: geometry -> sipcc -> grasp -> viz and apps (STYLE.md, issue 14).

Every module under sipcc_drake/geometry/ and sipcc_drake/sipcc/ is parsed (not imported) and
each import it makes, at any depth (a lazy import inside a function counts), is checked against
the layers above it. Relative imports are resolved against the module's own package.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: Packages above every layer checked here.
_ABOVE_THE_CORE = (
    "sipcc_drake.grasp", "sipcc_drake.viz", "sipcc_drake.physics", "sipcc_drake.models", "apps",
)

#: layer folder -> the packages its modules must not import.
FORBIDDEN = {
    "sipcc_drake/geometry": _ABOVE_THE_CORE + ("sipcc_drake.sipcc",),
    "sipcc_drake/sipcc": _ABOVE_THE_CORE,
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """(line, dotted name) of every module the source imports; ``from a import b`` gives both
    a and a.b (b may be a submodule). module: the dotted name of the source's own module."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            found.append((node.lineno, name))
            found += [(node.lineno, f"{name}.{alias.name}") for alias in node.names if alias.name != "*"]
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and (getattr(node.func, "attr", None) == "import_module"
                   or getattr(node.func, "id", None) == "__import__")):
            found.append((node.lineno, node.args[0].value))
    return found


def upward_imports(path: Path, forbidden: tuple[str, ...]) -> list[str]:
    """The imports of the module at path that reach a forbidden package, as "file:line name"."""
    module = _module_name(path)
    names = imported_modules(path.read_text(), module, is_package=path.name == "__init__.py")
    return [
        f"{path.relative_to(REPO)}:{line} imports {name}"
        for line, name in names
        if any(name == top or name.startswith(top + ".") for top in forbidden)
    ]


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports_nothing_above_it(layer):
    """No module of the geometry or solver-core layer imports grasp, viz, physics, models or apps
    (geometry not the solver core either)."""
    modules = sorted((REPO / layer).rglob("*.py"))
    assert modules, f"no modules under {layer}"
    found = [hit for path in modules for hit in upward_imports(path, FORBIDDEN[layer])]
    assert not found, "upward imports:\n" + "\n".join(found)


def test_the_check_sees_every_form_of_import():
    """Plain, from, relative, lazy and importlib imports of a layer above are all caught."""
    source = """
import sipcc_drake.grasp.problem
from sipcc_drake import viz
from ..physics import hold
from .. import models
def later():
    import apps.sipcc_grasp
    importlib.import_module("sipcc_drake.grasp")
from sipcc_drake.sipcc.problem import SipccProblem  # allowed
"""
    names = [name for _, name in imported_modules(source, "sipcc_drake.sipcc.solver")]
    hits = [n for n in names if any(n == t or n.startswith(t + ".") for t in _ABOVE_THE_CORE)]
    assert hits == [
        "sipcc_drake.grasp.problem", "sipcc_drake.viz", "sipcc_drake.physics", "sipcc_drake.physics.hold",
        "sipcc_drake.models", "apps.sipcc_grasp", "sipcc_drake.grasp",
    ]
