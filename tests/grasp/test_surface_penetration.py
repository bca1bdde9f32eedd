"""What slips between the object's cloud points (grasp/surface_penetration.py): box edges pressed into
a flat face are measured on the meshes, in both directions, and the success test sees them."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from palm_robots import box_collision, palm_robot
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from sipcc_drake.geometry.mesh_features import feature_points, sharp_edges, surface_lattice
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.problem import GraspProblem

COARSE = 3e-3
#: the two boxes of the test hand (m), 10 mm apart along their short edges
_BOX = (0.012, 0.004, 0.012)
_OFFSET_Y = 0.01


def _two_box_hand(tmp_path) -> tuple[str, str]:
    """A one-body robot with two box collision geometries side by side (two contact links)."""
    collisions = box_collision("left", _BOX, -_OFFSET_Y / 2) + box_collision("right", _BOX, _OFFSET_Y / 2)
    return palm_robot(tmp_path, "boxes", collisions)


@pytest.fixture(scope="module")
def boxes_case(grasp_cache, tmp_path_factory):
    urdf, hand = _two_box_hand(tmp_path_factory.mktemp("boxes"))
    prepared = prepare_case(GraspCase(robot=urdf, hand=hand, object="box", start="close", cloud_res=COARSE,
                                      sdf_res=COARSE), cache_dir=grasp_cache)
    return prepared, GraspProblem(prepared.setup, prepared.q_start)


def _between_cloud_points(cloud_O: np.ndarray, x_face: float) -> tuple[float, float]:
    """(y, z) in O on the +x face where no cloud point lies within 1 mm of either box's leading edge
    (the segments along z of the boxes' length, _OFFSET_Y apart): the cloud cannot see them."""
    face = cloud_O[np.abs(cloud_O[:, 0] - x_face) < 1e-9]
    for y in np.arange(-0.06, 0.06, 2.5e-4):
        for z in np.arange(-0.09, 0.09, 1e-3):
            clear = True
            for dz in (-_OFFSET_Y / 2, _OFFSET_Y / 2):
                near = (np.abs(face[:, 1] - y) < 1e-3) & (np.abs(face[:, 2] - z - dz) < _BOX[1] / 2 + 1e-3)
                clear = clear and not near.any()
            if clear:
                return float(y), float(z)
    raise AssertionError("no place on the face between cloud points")


def _edge_pressed(prepared, depth: float) -> np.ndarray:
    """q with the palm turned 45 degrees about the object's z axis, both boxes' leading vertical edges
    depth (m) inside the object's +x face (negative: that far outside), where no cloud point is."""
    setup = prepared.setup
    scene = setup.scene
    X_WO = scene.X_WO
    cloud_O = (setup.cloud_W.points - X_WO.translation()) @ X_WO.rotation().matrix()
    x_face = float(np.max(cloud_O[:, 0]))
    y, z = _between_cloud_points(cloud_O, x_face)
    # in O: boxes' y along O's z, turned 45 degrees about it so that one edge leads into -x
    R_OB = RotationMatrix.MakeZRotation(np.pi / 4) @ RotationMatrix.MakeXRotation(np.pi / 2)
    R_WB = X_WO.rotation() @ R_OB
    half = np.array(_BOX) / 2
    corners_B = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).reshape(3, -1).T * half
    lead = np.min((corners_B @ R_OB.matrix().T)[:, 0])  # the leading edge's x in O, body at 0
    p_OB = np.array([x_face - depth - lead, y, z])
    X_WB = X_WO @ RigidTransform(R_OB, p_OB)
    R_WP = scene.base_reference_R_W if scene.base_reference_R_W is not None else np.eye(3)
    q = np.array(prepared.q_start, dtype=float)
    q[:3] = RollPitchYaw(RotationMatrix(R_WP.T @ R_WB.matrix())).vector()
    q[3:6] = R_WP.T @ X_WB.translation()
    return q


def test_feature_points_of_a_box_are_its_corners_and_edges():
    """A tessellated box's sharp edges are its 12 edges (not the face diagonals), sampled at the spacing."""
    import trimesh

    box = trimesh.creation.box(extents=[0.01, 0.02, 0.03])
    assert len(sharp_edges(box.vertices, box.faces)) == 12
    points = feature_points(box.vertices, box.faces, 1e-3)
    # 8 corners and (10 - 1) + (20 - 1) + (30 - 1) interior points on each of 4 parallel edges
    assert len(points) == 8 + 4 * (9 + 19 + 29)
    on_edge = np.sum(np.isclose(np.abs(points), [0.005, 0.01, 0.015], atol=1e-12), axis=1) >= 2
    assert on_edge.all()


def test_surface_lattice_covers_a_triangle_within_its_spacing():
    """Every point of a triangle lies within spacing / sqrt(3) of a lattice sample."""
    vertices = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.013, 0.0]])
    samples = surface_lattice(vertices, np.array([[0, 1, 2]]), 1e-3)
    rng = np.random.default_rng(0)
    u, v = rng.uniform(size=(2, 2000))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    points = u[:, None] * vertices[1] + v[:, None] * vertices[2]
    gaps = np.min(np.linalg.norm(points[:, None] - samples[None], axis=2), axis=1)
    assert gaps.max() <= 1e-3 / np.sqrt(3) + 1e-12


def test_box_edges_between_cloud_points_fail_the_success_test(boxes_case):
    """Two box links pressed edge-first 0.8 mm into a flat face: the cloud points alone see less than
    the 1 mm limit (here nothing), but the links' edges inside the object sum to 1.6 mm and the test
    fails."""
    prepared, problem = boxes_case
    test = problem.success_test
    q = _edge_pressed(prepared, 8e-4)
    parts = test.penetration_depths(problem, q)
    np.testing.assert_allclose(parts["link_features"], [8e-4, 8e-4], atol=1e-6)
    # the face inside a 90 degree edge turned 45 degrees is at most 0.8 mm / sqrt(2) deep in the link
    assert np.all(parts["object_surface"] <= 8e-4 / np.sqrt(2) + 1e-6)
    assert np.all(parts["object_surface"] >= 8e-4 / np.sqrt(2) - 2e-4)  # sampled at 0.5 mm
    np.testing.assert_allclose(parts["cloud"], 0.0, atol=0.0)  # what the old test saw: it passed
    assert parts["link_features"].sum() > test.settings.penetration
    figures = test.figures(problem, q, np.zeros((0, 2)), np.zeros((0, problem.force_dim)))
    measured = dataclasses.replace(figures, penetration_exact=True,
                                   link_feature_penetration=float(parts["link_features"].sum()))
    failed = {c.name for c in test.conditions_with_penetration(measured) if not c.passed}
    assert "feature_penetration" in failed


def test_box_edges_just_off_the_face_pass(boxes_case):
    """The same two links 0.2 mm off the face: nothing of them is in the object, nothing of it in them."""
    prepared, problem = boxes_case
    test = problem.success_test
    q = _edge_pressed(prepared, -2e-4)
    parts = test.penetration_depths(problem, q)
    for name in ("cloud", "object_surface", "link_features"):
        np.testing.assert_allclose(parts[name], 0.0, atol=0.0, err_msg=name)
    assert test.exact_penetration(problem, q).sum() < test.settings.penetration


def test_feature_clearance_rows_see_the_pressed_edges(boxes_case):
    """The MPCC's feature rows: each pressed link's edge 0.8 mm deep (the object SDF's figure) puts its
    row over the bound; 0.2 mm off, every row and its gradient are zero."""
    prepared, problem = boxes_case
    assert not problem.feature_rows_active  # until the success test refuses features
    clearance = problem.feature_clearance
    bound = prepared.setup.settings.feature_clearance.max_depth
    pressed = _edge_pressed(prepared, 8e-4)
    np.testing.assert_allclose(clearance.depths(pressed), [8e-4, 8e-4], atol=5e-5)  # 1 mm grid, flat face
    values, _ = clearance.values_and_jacobian(pressed)
    assert np.all(values > bound)
    off_values, off_J = clearance.values_and_jacobian(_edge_pressed(prepared, -2e-4))
    np.testing.assert_allclose(off_values, 0.0, atol=0.0)
    np.testing.assert_allclose(off_J, 0.0, atol=0.0)



def _central_differences(clearance, q: np.ndarray, step: float = 1e-7) -> np.ndarray:
    """dc/dq of the feature rows by central differences of their values (step in rad and m)."""
    numeric = np.zeros((clearance.values_and_jacobian(q)[0].size, q.size))
    for i in range(q.size):
        dq = np.zeros(q.size)
        dq[i] = step
        plus, minus = clearance.values_and_jacobian(q + dq)[0], clearance.values_and_jacobian(q - dq)[0]
        numeric[:, i] = (plus - minus) / (2 * step)
    return numeric

def test_feature_clearance_gradient_matches_finite_differences(boxes_case):
    """dc/dq of the feature rows agrees with central differences of c (1e-7 rad and m steps)."""
    prepared, problem = boxes_case
    clearance = problem.feature_clearance
    q = _edge_pressed(prepared, 5e-4) + np.r_[0.01, -0.02, 0.015, 0.0, 0.0, 0.0]
    _, J = clearance.values_and_jacobian(q)
    numeric = _central_differences(clearance, q)
    assert np.abs(J).max() > 0
    np.testing.assert_allclose(J, numeric, atol=1e-6 * np.abs(J).max() + 1e-9)


def test_feature_rows_join_once_the_success_test_refuses_features(boxes_case, monkeypatch):
    """No feature rows in the MPCC until an iterate is refused for its links' features; then they are
    added to every later program (and with from_start, from the first)."""
    from pydrake.solvers import MathematicalProgram

    prepared, _ = boxes_case
    problem = GraspProblem(prepared.setup, prepared.q_start)

    def names(p):
        prog = MathematicalProgram()
        x = prog.NewContinuousVariables(p.num_variables, "x")
        return [b.evaluator().get_description() for b in p.add_extra_constraints(prog, x)]

    assert "feature_clearance" not in names(problem)
    real = problem.success_test.figures
    refused = lambda *a: dataclasses.replace(real(*a), penetration_exact=True, link_feature_penetration=2e-3)  # noqa: E731
    monkeypatch.setattr(problem.success_test, "figures", refused)
    problem.success_figures(prepared.q_start, np.zeros((0, 2)), np.zeros((0, problem.force_dim)))
    assert problem.feature_rows_active and "feature_clearance" in names(problem)
    settings = dataclasses.replace(prepared.setup.settings, feature_clearance=dataclasses.replace(
        prepared.setup.settings.feature_clearance, from_start=True))
    eager = GraspProblem(dataclasses.replace(prepared.setup, settings=settings), prepared.q_start)
    assert "feature_clearance" in names(eager)


def test_feature_rows_build_the_object_sdf_in_the_runs_cache(boxes_case, grasp_cache, tmp_path, monkeypatch):
    """The feature rows' object SDF (and the meshes they and the exact depths read) go to the setup's
    cache folder, the run's --cache-dir: the default folder gets nothing."""
    prepared, _ = boxes_case
    assert prepared.setup.cache_dir == Path(grasp_cache)
    run_cache, default_cache = tmp_path / "run", tmp_path / "default"
    monkeypatch.setenv("SIPCC_DRAKE_CACHE", str(default_cache))
    settings = dataclasses.replace(prepared.setup.settings, feature_clearance=dataclasses.replace(
        prepared.setup.settings.feature_clearance, object_sdf_res=COARSE))  # quick to build
    setup = dataclasses.replace(prepared.setup, settings=settings, cache_dir=run_cache)
    problem = GraspProblem(setup, prepared.q_start)
    assert problem.feature_clearance.field.spacing == pytest.approx(COARSE, rel=1e-12)
    problem.success_test.surface.links_in_object(prepared.q_start, np.arange(setup.num_links))
    assert len(list(run_cache.glob("sdf_*.npz"))) == 1
    assert not default_cache.exists() or not any(default_cache.iterdir())


def test_object_corner_inside_a_link_has_its_row_and_gradient(boxes_case):
    """With object_features, an object corner inside a link (a box link on the box's corner, turned
    a little): the link's row counts it, and dc/dq still agrees with central differences."""
    prepared, _ = boxes_case
    settings = dataclasses.replace(prepared.setup.settings, feature_clearance=dataclasses.replace(
        prepared.setup.settings.feature_clearance, object_features=True))
    setup = dataclasses.replace(prepared.setup, settings=settings)
    clearance = GraspProblem(setup, prepared.q_start).feature_clearance
    X_WO = setup.scene.X_WO
    corner_O = np.array([0.03, 0.08, 0.105])  # the box object's (+x, +y, +z) corner
    R_OB = RotationMatrix(RollPitchYaw(0.1, -0.05, 0.08))
    half = np.array(_BOX) / 2
    # the left box's centre placed so that the corner is 1 mm inside its -x, -y, -z corner region
    p_OB = corner_O + R_OB.multiply(half - 1e-3) - R_OB.multiply(np.array([0.0, -_OFFSET_Y / 2, 0.0]))
    X_WB = X_WO @ RigidTransform(R_OB, p_OB)
    R_WP = setup.scene.base_reference_R_W if setup.scene.base_reference_R_W is not None else np.eye(3)
    q = np.array(prepared.q_start, dtype=float)
    q[:3] = RollPitchYaw(RotationMatrix(R_WP.T @ X_WB.rotation().matrix())).vector()
    q[3:6] = R_WP.T @ X_WB.translation()
    links, d, _, _ = clearance._object_features_inside(q)
    assert links.size and np.min(d) < 0.0  # (a 3 mm SDF of a 4 mm thick box: far from exact)
    _, J = clearance.values_and_jacobian(q)
    numeric = _central_differences(clearance, q)
    np.testing.assert_allclose(J, numeric, atol=1e-5 * np.abs(J).max() + 1e-9)
