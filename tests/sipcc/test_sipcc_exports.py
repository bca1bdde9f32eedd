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


def test_mpcc_package_exports_its_names():
    """sipcc_drake.sipcc.mpcc (build, re-centre, solve) exports what it always did, one backend per solver."""
    import sipcc_drake.sipcc.mpcc as mpcc
    from sipcc_drake.sipcc.mpcc.solve import BACKENDS
    from sipcc_drake.sipcc.settings import MpccSettings

    assert set(mpcc.__all__) == {
        "MpccProgram", "MpccStep", "build_mpcc", "prepare_mpcc", "rewarm_mpcc", "solve_mpcc"
    }
    for name in mpcc.__all__:
        assert getattr(mpcc, name) is getattr(sipcc, name), name
    assert set(BACKENDS) == {"snopt", "ipopt"}
    limits = {"snopt": "Major iterations limit", "ipopt": "max_iter"}
    for name, backend in BACKENDS.items():
        solver = backend.make_solver()
        options = backend.solver_options(solver, 7, MpccSettings(solver=name)).options
        assert options[solver.solver_id().name()][limits[name]] == 7  # the build's major-iteration limit
