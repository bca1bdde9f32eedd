"""The solver core's public names."""

import importlib

import sipcc_drake.sipcc as sipcc


def test_every_exported_name_imports():
    """Every name in sipcc_drake.sipcc.__all__ exists and is importable from the package."""
    module = importlib.import_module("sipcc_drake.sipcc")
    assert sipcc.__all__, "nothing exported"
    for name in sipcc.__all__:
        assert getattr(module, name) is not None, name


def test_solver_core_imports_no_grasp_or_meshcat():
    """The generic solver modules do not import the grasp formulation or Meshcat."""
    import pathlib

    root = pathlib.Path(sipcc.__file__).parent
    for path in root.rglob("*.py"):
        text = path.read_text()
        assert "sipcc_drake.grasp" not in text, path
        assert "Meshcat" not in text, path
