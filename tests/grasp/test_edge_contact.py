"""Contacts at an object's sharp edges (grasp/edge_contact.py, geometry/edge_probes.py): a plate
flush on the box's face may push at a cloud point beside the vertical edge, a plate touching only
the edge, tilted 30-45 degrees, may not; the success test refuses such a push."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from palm_robots import box_collision, palm_robot
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from sipcc_drake.geometry.edge_probes import NO_EDGE, NO_PROBE, edge_probes
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.edge_contact import narrowed_friction
from sipcc_drake.grasp.problem import GraspProblem
from sipcc_drake.grasp.robust import RobustGraspProblem
from sipcc_drake.grasp.scenarios import RobustSettings, RobustSolveSettings

COARSE = 3e-3
#: the plate link (m): thickness along its x, then width and height
_PLATE = (0.004, 0.02, 0.02)


def _plate_hand(tmp_path) -> tuple[str, str]:
    """A one-body robot whose one collision geometry is a plate."""
    return palm_robot(tmp_path, "plate", box_collision("pad", _PLATE))


@pytest.fixture(scope="module")
def plate_case(grasp_cache, tmp_path_factory):
    """The plate against the box, and its problem (the edge rows from the start, the default)."""
    urdf, hand = _plate_hand(tmp_path_factory.mktemp("plate"))
    prepared = prepare_case(GraspCase(robot=urdf, hand=hand, object="box", start="close", cloud_res=COARSE,
                                      sdf_res=COARSE / 3), cache_dir=grasp_cache)
    assert prepared.setup.settings.edge_contact.from_start
    return prepared, GraspProblem(prepared.setup, prepared.q_start)


def _in_object_frame(setup):
    X_WO = setup.scene.X_WO
    cloud_O = (setup.cloud_W.points - X_WO.translation()) @ X_WO.rotation().matrix()
    normals_O = setup.cloud_W.normals @ X_WO.rotation().matrix()
    return cloud_O, normals_O


def _edge_point(setup) -> tuple[int, np.ndarray]:
    """A cloud point on the +x face within a cloud spacing of the (+x, +y) vertical edge, with a
    probe, the nearest mid-height; and (x, y, z) in O of the edge beside it."""
    cloud_O, normals_O = _in_object_frame(setup)
    on_face = normals_O[:, 0] > 0.99
    near = np.flatnonzero(on_face & (cloud_O[:, 1].max() - cloud_O[:, 1] < COARSE) & (setup.edge_probes >= 0))
    index = int(near[np.argmin(np.abs(cloud_O[near, 2]))])
    return index, np.array([cloud_O[:, 0].max(), cloud_O[:, 1].max(), cloud_O[index, 2]])


def _plate_pose(prepared, corner: np.ndarray, tilt_deg: float) -> np.ndarray:
    """q with the plate's face on the box's +x face over the (+x, +y) vertical edge (its far half past
    the edge), turned by tilt_deg about that edge toward the +y face: touching only the edge."""
    scene = prepared.setup.scene
    # flush: plate x along O's +x, its inner face on the box's face, centred 4 mm short of the edge
    p_OB = np.array([corner[0] + _PLATE[0] / 2, corner[1] - 0.004, corner[2]])
    X_OB_flush = RigidTransform(p_OB)
    edge = RigidTransform(corner)
    turn = RigidTransform(RotationMatrix.MakeZRotation(np.radians(tilt_deg)))
    X_OB = edge @ turn @ edge.inverse() @ X_OB_flush
    X_WB = scene.X_WO @ X_OB
    R_WP = scene.base_reference_R_W if scene.base_reference_R_W is not None else np.eye(3)
    q = np.array(prepared.q_start, dtype=float)
    q[:3] = RollPitchYaw(RotationMatrix(R_WP.T @ X_WB.rotation().matrix())).vector()
    q[3:6] = R_WP.T @ X_WB.translation()
    return q


def test_probes_of_a_box_lie_on_the_same_face_farther_from_the_edge():
    """On a sampled box, every point within the radius of an edge is coded; each probe lies on its
    point's face, farther from the edge than its point (away from the corners), about the probe
    distance away."""
    box = trimesh.creation.box(extents=[0.04, 0.04, 0.04])
    points, faces = trimesh.sample.sample_surface_even(box, 6000, seed=0)
    normals = box.face_normals[faces]
    probes = edge_probes(points, normals, box.vertices, box.faces, 3e-3, 3e-3)
    edge_distance = 0.02 - np.sort(np.abs(points), axis=1)[:, 1]  # second largest coordinate
    assert np.all(probes[edge_distance > 3e-3 + 1e-9] == NO_EDGE)
    has = probes >= 0
    assert has.sum() > 0.8 * np.sum(edge_distance <= 3e-3)
    # the edges are sampled 0.75 mm apart: a point 2.9 mm from an edge is within 3 mm of a sample
    assert np.all(probes[edge_distance < 2.9e-3] != NO_EDGE)
    np.testing.assert_allclose(np.einsum("ij,ij->i", normals[probes[has]], normals[has]), 1.0, atol=1e-9)
    # away from the corners, where moving off one edge may approach the other
    other_edge = 0.02 - np.sort(np.abs(points), axis=1)[:, 0]
    clear = has & (other_edge > 7e-3)
    assert clear.sum() > 0.5 * has.sum()
    assert np.all(edge_distance[probes[clear]] > edge_distance[clear])
    gap = np.linalg.norm(points[probes[has]] - points[has], axis=1)
    assert np.all((gap > 1.5e-3) & (gap < 5e-3))
    assert np.isin(probes, [NO_EDGE, NO_PROBE]).sum() + has.sum() == len(points)


def test_a_tilted_link_at_the_edge_may_not_push_a_flush_one_may(plate_case):
    """The edge row h: a plate flush on the face has the same distance at the point and its probe (h
    < 0: it may push); turned 30 degrees about the edge it lifts off the face (h > 0: no force); the
    MPCC's gated row, load * h <= tau, is then violated by a 1 N push and met by the flush plate."""
    prepared, problem = plate_case
    setup = prepared.setup
    index, corner = _edge_point(setup)
    Y = problem.join(np.array([0]), np.array([index]))
    assert problem.gated_row_points(Y).tolist() == [0]
    flush, tilted = _plate_pose(prepared, corner, 0.0), _plate_pose(prepared, corner, 30.0)
    np.testing.assert_allclose(problem.constraint_values(flush, Y), 0.0, atol=1e-4)
    assert problem.gated_rows_values(flush, Y)[0] < 0.0
    h_tilted = problem.gated_rows_values(tilted, Y)[0]
    probe_gap = np.linalg.norm(setup.cloud_W.points[setup.edge_probes[index]] - setup.cloud_W.points[index])
    # the gap opens by the probe's extra distance from the edge times sin(30), less the allowance
    max_tilt = setup.settings.edge_contact.max_tilt_deg  # 20 degrees: a 30 degree tilt is beyond it
    assert max_tilt < 30.0
    assert h_tilted > 0.5 * probe_gap * (np.sin(np.radians(30.0)) - np.sin(np.radians(max_tilt)))

    from sipcc_drake.sipcc.mpcc.program import build_mpcc
    from sipcc_drake.sipcc.settings import MpccSettings

    Z = np.zeros((1, problem.force_dim))
    Z[0, problem.normal_force_index] = 1.0
    tau = 1e-5
    for q, allowed in ((flush, True), (tilted, False)):
        mpcc = build_mpcc(problem, q, Y, Z, tau, MpccSettings())
        evaluator = mpcc.bindings["gated"].evaluator()
        row = evaluator.Eval(np.concatenate([q, [1.0]]))[0]
        assert (row <= evaluator.upper_bound()[0]) == allowed


def test_edge_rows_gradient_matches_finite_differences(plate_case):
    """dh/dq of the edge rows agrees with central differences of h (1e-7 rad and m steps)."""
    prepared, problem = plate_case
    index, corner = _edge_point(prepared.setup)
    Y = problem.join(np.array([0]), np.array([index]))
    q = _plate_pose(prepared, corner, 20.0) + np.r_[0.01, -0.02, 0.015, 1e-4, 0.0, 2e-4]
    _, J = problem.gated_rows(q, Y)
    step = 1e-7
    numeric = np.zeros_like(J)
    for i in range(q.size):
        dq = np.zeros(q.size)
        dq[i] = step
        plus, minus = problem.gated_rows_values(q + dq, Y), problem.gated_rows_values(q - dq, Y)
        numeric[:, i] = (plus - minus) / (2 * step)
    assert np.abs(J).max() > 0
    np.testing.assert_allclose(J, numeric, atol=1e-5 * np.abs(J).max() + 1e-9)


def test_edge_points_get_the_narrowed_pyramid(plate_case):
    """An index point beside the edge gets friction tan(atan(mu) - max_tilt), one mid-face the full mu."""
    prepared, problem = plate_case
    setup = prepared.setup
    index, _ = _edge_point(setup)
    middle = int(np.argmin(np.linalg.norm(_in_object_frame(setup)[0] - [0.03, 0.0, 0.0], axis=1)))
    assert setup.edge_probes[middle] == NO_EDGE
    A = problem.conic_matrix(problem.join(np.array([0, 0]), np.array([index, middle])))
    narrowed = narrowed_friction(setup.friction, setup.settings.edge_contact.max_tilt_deg)
    np.testing.assert_allclose(A[:, 0, problem.normal_force_index], [narrowed, setup.friction], rtol=1e-12)


def test_every_robust_field_gets_the_narrowed_pyramid_at_an_edge(plate_case):
    """In a robust grasp each scenario's field at an edge point has the narrowed pyramid (at the
    robust friction margin), one mid-face the margin's full pyramid."""
    prepared, _ = plate_case
    setup = prepared.setup
    margin = 0.1
    robust = RobustGraspProblem(setup, prepared.q_start,
                                RobustSettings(scale=0.5, solve=RobustSolveSettings(friction_margin=margin)))
    index, _ = _edge_point(setup)
    middle = int(np.argmin(np.linalg.norm(_in_object_frame(setup)[0] - [0.03, 0.0, 0.0], axis=1)))
    A = robust.conic_matrix(robust.join(np.array([0, 0]), np.array([index, middle])))
    S, r = robust.num_scenarios, robust.field_dim
    mu = setup.friction * (1.0 - setup.settings.contact.friction_margin) * (1.0 - margin)
    narrowed = narrowed_friction(mu, setup.settings.edge_contact.max_tilt_deg)
    m_h = A.shape[1] // S
    for j in range(S):
        normal = j * r + robust.field_dim - 1
        np.testing.assert_allclose(A[:, j * m_h, normal], [narrowed, mu], rtol=1e-12)
        others = np.delete(np.arange(S * r), np.arange(j * r, (j + 1) * r))
        assert not np.any(A[:, j * m_h:(j + 1) * m_h, others])


def test_success_test_refuses_an_edge_push_from_a_tilted_plate(plate_case):
    """A 1 N push along the face normal at the edge point: 0 degrees from a flush plate's normal (within
    the 35 degree cone), 45 degrees from a plate turned 45 degrees about the edge (refused)."""
    prepared, problem = plate_case
    index, corner = _edge_point(prepared.setup)
    Y = problem.join(np.array([0]), np.array([index]))
    Z = np.zeros((1, problem.force_dim))
    Z[0, problem.normal_force_index] = 1.0
    test = problem.success_test
    loaded = np.array([True])
    flush = test.edge_force_angle(problem, _plate_pose(prepared, corner, 0.0), Y, Z, loaded)
    tilted = test.edge_force_angle(problem, _plate_pose(prepared, corner, 45.0), Y, Z, loaded)
    limit = np.degrees(np.arctan(prepared.setup.friction))
    assert flush < 1.0
    assert tilted > limit
    np.testing.assert_allclose(tilted, 45.0, atol=2.0)


def test_edge_rows_join_once_the_success_test_refuses_an_edge_push(plate_case):
    """With from_start False, no edge rows and no narrowed pyramid until the success test has
    measured a push at an edge outside its link's cone; then both, for the rest of the solve."""
    prepared, _ = plate_case
    settings = prepared.setup.settings
    lazy = dataclasses.replace(
        settings, edge_contact=dataclasses.replace(settings.edge_contact, from_start=False))
    problem = GraspProblem(dataclasses.replace(prepared.setup, settings=lazy), prepared.q_start)
    index, corner = _edge_point(prepared.setup)
    Y = problem.join(np.array([0]), np.array([index]))
    Z = np.zeros((1, problem.force_dim))
    Z[0, problem.normal_force_index] = 1.0
    assert problem.gated_row_points(Y).size == 0
    assert problem.conic_matrix(Y)[0, 0, problem.normal_force_index] == pytest.approx(prepared.setup.friction)
    problem.success_figures(_plate_pose(prepared, corner, 0.0), Y, Z)  # flush: nothing refused
    assert not problem.edge_rows_active
    problem.success_figures(_plate_pose(prepared, corner, 45.0), Y, Z)
    assert problem.edge_rows_active
    assert problem.gated_row_points(Y).tolist() == [0]
    assert problem.conic_matrix(Y)[0, 0, problem.normal_force_index] < prepared.setup.friction
