"""The humanoid holding the big sphere (paper Table I, humanoid rows): sidecar, settings, one solve.

The solve is the close case at the sidecar's resolution (1 mm cloud and SDFs, built once per
session in the session's geometry cache: about 30 s); the independent checker recomputes its
physics from the JSON alone, self-collision between unfiltered links included.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from grasp_paths import load_checker
from tolerances import VALUE_ATOL

from sipcc_drake.errors import ModelError
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.problem import GraspProblem
from sipcc_drake.grasp.settings import default_grasp_solver_settings
from sipcc_drake.grasp.sidecar import apply_overrides
from sipcc_drake.grasp.solve import solve_grasp

HUMANOID_DIR = Path(__file__).resolve().parents[2] / "models" / "humanoid"
SIDECAR = json.loads((HUMANOID_DIR / "humanoid.grasp.json").read_text())


@pytest.fixture(scope="module")
def close_case():
    """The prepared humanoid close case at the sidecar's defaults."""
    return prepare_case(GraspCase(robot="humanoid", object="big_sphere", start="close"))


@pytest.fixture(scope="module")
def close_solve(close_case):
    """(GraspResult, JSON dict) of the close case solved with LSO and the humanoid's settings."""
    settings = close_case.solver_settings()
    result = solve_grasp(close_case.setup, close_case.q_start, oracle="LSO", settings=settings)
    return result, result.to_json()


def test_sidecar_matches_the_model_files():
    """The sidecar's contact links are humanoid.json's, its starts starts.json's, its resolution 1 mm."""
    model = json.loads((HUMANOID_DIR / "humanoid.json").read_text())
    starts = json.loads((HUMANOID_DIR / "starts.json").read_text())
    assert SIDECAR["contact_links"] == model["contact_links"]
    assert len(SIDECAR["contact_links"]) == 43
    for name in ("close", "far"):
        assert SIDECAR["starts"][name] == {"base": starts["base"], "joints": starts[name]}
    assert SIDECAR["cloud_res"] == 1e-3 and SIDECAR["sdf_res"] == 1e-3


def test_apply_overrides_replaces_nested_fields_only():
    """A nested override changes the named fields and leaves every other field at its default."""
    base = default_grasp_solver_settings()
    overrides = {"termination": {"penetration_tolerance": 5e-4}, "mpcc": {"major_step_limit": 0.05}}
    tuned = apply_overrides(base, overrides, "t")
    assert tuned.termination.penetration_tolerance == pytest.approx(5e-4, rel=1e-12)
    assert tuned.mpcc.major_step_limit == pytest.approx(0.05, rel=1e-12)
    assert tuned.termination.balance_tolerance == base.termination.balance_tolerance
    assert tuned.line_search == base.line_search


@pytest.mark.parametrize(
    "overrides",
    [
        {"termination": {"no_such_field": 1}},
        {"nope": {}},
        {"termination": {"penetration_tolerance": -1.0}},
        [],
    ],
)
def test_apply_overrides_rejects_bad_fields(overrides):
    """An unknown field, a value the settings refuse, or a non-object raises ModelError naming where."""
    with pytest.raises(ModelError, match="where"):
        apply_overrides(default_grasp_solver_settings(), overrides, "where")


def test_humanoid_case_takes_its_sidecar(close_case):
    """The prepared case has the sidecar's resolutions, 43 links, its named start and its solver overrides."""
    setup = close_case.setup
    assert close_case.palm is None  # no palm fields: named starts only
    assert setup.settings.discretization.cloud_res == SIDECAR["cloud_res"]
    assert setup.settings.discretization.sdf_res == SIDECAR["sdf_res"]
    # the sidecar's own resolution is built as given: the grid budget fits only the paper's default
    assert setup.sdf_resolutions == [SIDECAR["sdf_res"]] * len(setup.sdfs)
    assert setup.link_names == SIDECAR["contact_links"]
    names = setup.scene.q_names()
    assert len(names) == 63
    start = SIDECAR["starts"]["close"]
    np.testing.assert_allclose(close_case.q_start[:6], start["base"], rtol=0, atol=VALUE_ATOL)
    for joint, value in start["joints"].items():
        assert close_case.q_start[names.index(joint)] == pytest.approx(value, abs=VALUE_ATOL), joint
    settings = close_case.solver_settings(max_iters=7)
    assert settings.termination.max_outer_iterations == 7  # the caller's arguments come last
    for field, value in SIDECAR["solver_overrides"]["termination"].items():
        assert getattr(settings.termination, field) == pytest.approx(value, rel=1e-12), field


def test_close_start_is_clear_of_the_sphere_and_itself(close_case):
    """At the close start no link touches the sphere and the self-collision constraint holds."""
    problem = GraspProblem(close_case.setup, close_case.q_start)
    _, g_star = problem.deepest_points(close_case.q_start)
    assert g_star.min() > 0.0
    assert g_star.min() < 0.02  # near: the arms are around the sphere
    constraint = problem._self_collision_constraint()
    assert constraint is not None
    assert constraint.CheckSatisfied(close_case.q_start, 1e-9)


def test_close_case_converges_and_passes_the_checker(close_solve):
    """The close case converges under the paper's success test and the independent checker agrees."""
    result, data = close_solve
    assert result.converged, result.sipcc.reason
    metrics = result.metrics
    assert metrics.penetration_m < 1e-3
    assert metrics.complementarity_gap < 1e-2
    assert metrics.balance_residual < 1e-2
    assert [link["name"] for link in data["links"]] == SIDECAR["contact_links"]
    report = load_checker()(data)
    assert report.passed, report.summary()
    assert report.n_force_contacts >= 3
    assert len(report.self_penetration_m) > 500  # unfiltered link pairs were checked, not skipped
    assert report.max_self_penetration_m < 1e-3


def test_close_solution_has_no_self_collision_anywhere(close_case, close_solve):
    """At the solution no unfiltered pair of any robot links (legs and head too) interpenetrates."""
    result, _ = close_solve
    scene = close_case.setup.scene
    context = scene.diagram.CreateDefaultContext()
    scene.plant.SetPositions(scene.plant.GetMyMutableContextFromRoot(context), result.q)
    query = scene.scene_graph.get_query_output_port().Eval(scene.scene_graph.GetMyContextFromRoot(context))
    pairs = query.ComputeSignedDistancePairwiseClosestPoints(0.01)
    assert pairs  # the hands are near each other and the torso: some pairs are within 1 cm
    assert min(pair.distance for pair in pairs) > -1e-4


def test_auto_is_the_humanoids_named_close_start(close_case):
    """The humanoid has no palm: the default start (auto) is its grasp sidecar's named close start."""
    auto = prepare_case(GraspCase(robot="humanoid", object="big_sphere"))
    assert auto.case.start == "auto" and auto.candidates == []
    np.testing.assert_allclose(auto.q_start, close_case.q_start, rtol=0, atol=VALUE_ATOL)
