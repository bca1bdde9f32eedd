"""Shared, session-scoped grasp fixtures.

Coarse cases (3 mm cloud and SDFs, quick to build) for the formulation tests, and one full
solve at the paper's resolution for the end-to-end checks; all in the session's temporary
geometry cache (tests/conftest.py).
"""

from __future__ import annotations

import pytest
from cli_checks import run_main

from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.problem import GraspProblem

COARSE = 3e-3


@pytest.fixture(scope="session")
def grasp_cache(session_cache):
    """The geometry cache of the grasp cases: the session's temporary one (also $SIPCC_DRAKE_CACHE)."""
    return session_cache


def _coarse(grasp_cache, obj: str, start: str):
    prepared = prepare_case(
        GraspCase(object=obj, start=start, cloud_res=COARSE, sdf_res=COARSE), cache_dir=grasp_cache
    )
    return prepared, GraspProblem(prepared.setup, prepared.q_start)


@pytest.fixture(scope="session")
def coarse_sphere(grasp_cache):
    """(PreparedCase, GraspProblem): the gripper at its close start beside the sphere, 3 mm geometry."""
    return _coarse(grasp_cache, "sphere", "close")


@pytest.fixture(scope="session")
def coarse_glass(grasp_cache):
    """(PreparedCase, GraspProblem): the gripper at its close start beside the wine glass, 3 mm geometry."""
    return _coarse(grasp_cache, "wineglass", "close")


@pytest.fixture(scope="session")
def glass_solve():
    """(PreparedCase, GraspResult, JSON dict): the wine glass from the close start, paper resolution, LSO."""
    from sipcc_drake.grasp.solve import solve_grasp

    prepared = prepare_case(GraspCase(object="wineglass", start="close"))
    result = solve_grasp(prepared.setup, prepared.q_start, oracle="LSO", settings=prepared.solver_settings())
    data = result.to_json()
    data["settings"]["case"] = prepared.describe()
    return prepared, result, data


@pytest.fixture
def cli(grasp_cache, monkeypatch, capsys):
    """Run sipcc-grasp's main(argv) in this process with the session's cache: (exit code, stdout,
    stderr)."""
    from apps.sipcc_grasp import main

    monkeypatch.setenv("SIPCC_DRAKE_CACHE", str(grasp_cache))

    def run(*argv):
        return run_main(main, capsys, argv)

    return run
