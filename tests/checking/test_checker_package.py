"""The independent checker is importable from the package and stays independent of the solver."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CHECKER = REPO / "sipcc_drake" / "checking" / "grasp_checker.py"


def test_checker_imports_nothing_from_sipcc_drake():
    """sipcc_drake/checking/grasp_checker.py imports no sipcc_drake module (success test, metrics)."""
    names = []
    for node in ast.walk(ast.parse(CHECKER.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names.append("." * node.level + (node.module or ""))
    assert names, "no imports parsed"
    assert not [n for n in names if n.startswith(("sipcc_drake", "."))], names


def test_tests_copy_is_the_package_checker():
    """tests/grasp_checker.py re-exports the package's check_grasp_result itself, not a copy."""
    import grasp_checker

    from sipcc_drake.checking import check_grasp_result

    assert grasp_checker.check_grasp_result is check_grasp_result
    assert callable(grasp_checker.main)


def test_every_exported_name_imports():
    """Every name in sipcc_drake.checking.__all__ and sipcc_drake.batch.__all__ exists on the package."""
    import sipcc_drake.batch as batch
    import sipcc_drake.checking as checking

    for package in (checking, batch):
        for name in package.__all__:
            assert getattr(package, name) is not None, name


def test_the_batch_package_imports_no_dask():
    """Importing sipcc_drake.batch (spec, store, worker) leaves Dask unimported: only the engine needs it."""
    import subprocess
    import sys

    code = "import sys, sipcc_drake.batch; print('distributed' in sys.modules or 'dask' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr
