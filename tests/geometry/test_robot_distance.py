"""Tests of RobotObjectDistance: q-gradients, deepest points, helpers (toy hand, gripper)."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_helpers import (
    GRIPPER_URDF,
    WINEGLASS_OBJ,
    away_from_cell_faces,
    gripper_glass_distance,
    requires_gripper,
    toy_sphere_distance,
)
from tolerances import DISTANCE_ATOL, SQUARED_DISTANCE_ATOL, assert_k_smallest, assert_selection

from sipcc_drake.errors import InputError
from sipcc_drake.geometry import RobotObjectDistance
from sipcc_drake.geometry.plant_links import collision_mesh_links


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return toy_sphere_distance(tmp_path_factory.mktemp("toy"))


def toy_configurations(n, seed):
    """Random toy-hand configurations near the sphere: rpy, xyz, knuckle angle."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield np.r_[
            rng.uniform(-1.2, 1.2, 3), rng.uniform(-0.03, 0.03, 3) + [0, 0, 0.03], rng.uniform(-1, 1)
        ]


def finite_difference_dq(distance, q, links, points, h=1e-7):
    """(N, nq) central differences of distances_only in q."""
    cols = []
    for k in range(q.size):
        e = np.zeros_like(q)
        e[k] = h
        cols.append(
            (distance.distances_only(q + e, links, points) - distance.distances_only(q - e, links, points))
            / (2 * h)
        )
    return np.column_stack(cols)


def smooth_pairs(distance, q, links, points):
    """Mask of (link, point) pairs whose point sits inside a grid cell, away from faces."""
    ok = np.zeros(links.size, dtype=bool)
    for link in np.unique(links):
        sel = np.flatnonzero(links == link)
        X_WG = distance.pose_of_link(q, int(link))
        p_G = (X_WG.inverse() @ distance.cloud_W.points[points[sel]].T).T
        ok[sel] = away_from_cell_faces(distance.sdfs[link], p_G, margin=0.01)
    return ok


def test_toy_gradient_matches_finite_differences(toy):
    """On a plant with an RpyFloatingJoint base, d_dq equals finite differences in q."""
    distance, _ = toy
    rng = np.random.default_rng(0)
    checked = 0
    for q in toy_configurations(6, seed=1):
        # points near each link (where gradients matter) plus random ones
        near = [distance.points_within(q, link, 0.01)[0][:100] for link in range(2)]
        far = rng.integers(0, len(distance.cloud_W), 100)
        points = np.concatenate([*near, far])
        links = np.concatenate([np.full(near[0].size, 0), np.full(near[1].size, 1), rng.integers(0, 2, 100)])
        d, d_dq = distance.distances(q, links, points)
        assert d.shape == (links.size,) and d_dq.shape == (links.size, q.size)
        # distances_only may take the one-link path (another frame change): equal to rounding
        np.testing.assert_allclose(d, distance.distances_only(q, links, points), rtol=0, atol=DISTANCE_ATOL)
        ok = smooth_pairs(distance, q, links, points)
        fd = finite_difference_dq(distance, q, links[ok], points[ok])
        np.testing.assert_allclose(d_dq[ok], fd, atol=2e-6)
        checked += ok.sum()
    assert checked > 300


def test_toy_deepest_points_match_brute_force(toy):
    """deepest_points gives each link's least signed distance over the whole cloud."""
    distance, _ = toy
    all_points = np.arange(len(distance.cloud_W))
    for q in toy_configurations(25, seed=2):
        index, d = distance.deepest_points(q)
        for link in range(distance.num_links):
            brute = distance.link_distances(q, link, all_points)
            assert d[link] == pytest.approx(brute.min(), abs=1e-12)
            assert brute[index[link]] == pytest.approx(brute.min(), abs=1e-12)


def test_toy_deepest_points_repeated_and_alternating_q(toy):
    """Repeated calls at one q (served from the last result) and alternating q give the exact minima."""
    distance, _ = toy
    all_points = np.arange(len(distance.cloud_W))
    q1, q2 = toy_configurations(2, seed=5)
    for q in (q1, q1, q2, q1, q2.copy(), q2):
        index, d = distance.deepest_points(q)
        brute = np.array([distance.link_distances(q, link, all_points).min()
                          for link in range(distance.num_links)])
        np.testing.assert_allclose(d, brute, atol=1e-12)
        index[:] = -1  # the caller owns what it got: the next call is not affected
        d[:] = np.nan


def test_toy_deepest_far_away(toy):
    """A hand far from the object still gets the exact minimum (a positive lower bound)."""
    distance, _ = toy
    all_points = np.arange(len(distance.cloud_W))
    q = np.r_[0.3, 0.2, 0.1, 0.4, -0.3, 0.5, 0.2]
    index, d = distance.deepest_points(q)
    for link in range(2):
        brute = distance.link_distances(q, link, all_points)
        assert d[link] == pytest.approx(brute.min(), abs=1e-12) and d[link] > 0.1


def test_points_within_and_neighbourhood(toy):
    """points_within returns the points within the distance; neighbourhood the k nearest, nearest
    first (both up to ties within rounding: brute force computes its distances otherwise)."""
    distance, _ = toy
    q = next(toy_configurations(1, seed=3))
    all_points = np.arange(len(distance.cloud_W))
    for link in range(2):
        brute = distance.link_distances(q, link, all_points)
        idx, d = distance.points_within(q, link, 0.004)
        assert_selection(idx, brute, 0.004, DISTANCE_ATOL)
        np.testing.assert_allclose(d, brute[idx], rtol=0, atol=DISTANCE_ATOL)
    idx, d = distance.neighbourhood(q, 1, 10, k=300)
    p = distance.cloud_W.points
    assert_k_smallest(idx, np.linalg.norm(p - p[10], axis=1), 300, DISTANCE_ATOL, ordered=True)
    np.testing.assert_allclose(d, distance.link_distances(q, 1, idx), rtol=0, atol=DISTANCE_ATOL)


def test_pose_of_link(toy):
    """pose_of_link is the body pose composed with X_BG."""
    distance, _ = toy
    q = next(toy_configurations(1, seed=4))
    plant = distance.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    body = plant.GetBodyByName("finger")
    X_WG = plant.EvalBodyPoseInWorld(context, body).multiply(distance.X_BG[1])
    np.testing.assert_allclose(
        distance.pose_of_link(q, 1).GetAsMatrix4(), X_WG.GetAsMatrix4(), atol=1e-14
    )


def test_collision_mesh_links(toy):
    """collision_mesh_links finds both OBJ collision meshes with their X_BG."""
    distance, scene_graph = toy
    found = collision_mesh_links(distance.plant, scene_graph)
    assert [f.body.name() for f in found] == ["palm", "finger"]
    np.testing.assert_allclose(
        found[1].X_BG.GetAsMatrix4(), distance.X_BG[1].GetAsMatrix4(), atol=1e-12
    )
    assert found[1].load_mesh().is_watertight


def test_bad_inputs(toy):
    """Wrong q length, mismatched index arrays and out-of-range links raise InputError."""
    distance, _ = toy
    q = next(toy_configurations(1, seed=5))
    with pytest.raises(InputError, match="nq"):
        distance.deepest_points(q[:-1])
    with pytest.raises(InputError):
        distance.distances(q, [0, 1], [0])
    with pytest.raises(InputError):
        distance.distances(q, [2], [0])
    with pytest.raises(InputError):
        RobotObjectDistance(distance.plant, list(zip(distance.bodies, distance.X_BG)), [], distance.cloud_W)


# ---------------------------------------------------------------------------- gripper


@pytest.fixture(scope="module")
def gripper(tmp_path_factory):
    return gripper_glass_distance(tmp_path_factory.mktemp("cache"))


def gripper_configurations(distance, n, seed):
    """Gripper configurations around the glass bowl: palm facing +y at the bowl's height,
    joints uniform within limits."""
    plant = distance.plant
    rng = np.random.default_rng(seed)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    base = plant.GetJointByName("base")
    start = base.position_start()
    for _ in range(n):
        q = rng.uniform(np.clip(lower, -1, 1), np.clip(upper, -1, 1))
        q[start : start + 3] = [-np.pi / 2, 0.0, 0.0] + rng.normal(scale=[0.2, 0.2, 0.3])
        q[start + 3 : start + 6] = [0.0, -0.22, 0.2] + rng.normal(scale=0.02, size=3)
        yield q


@requires_gripper
def test_gripper_has_thirteen_mesh_links(gripper):
    """The gripper has 13 collision-mesh links (palm, 3 x knuckle + 3 phalanges)."""
    assert gripper.num_links == 13


@requires_gripper
def test_gripper_deepest_points_match_brute_force(gripper):
    """Around the wine glass, deepest_points equals brute force for every link."""
    all_points = np.arange(len(gripper.cloud_W))
    touching = 0
    for q in gripper_configurations(gripper, 6, seed=1):
        index, d = gripper.deepest_points(q)
        for link in range(gripper.num_links):
            brute = gripper.link_distances(q, link, all_points)
            assert d[link] == pytest.approx(brute.min(), abs=1e-12)
            assert brute[index[link]] == pytest.approx(brute.min(), abs=1e-12)
        touching += (d < 0.002).sum()
    assert touching > 5  # the configurations do put links on or in the glass


@requires_gripper
def test_gripper_gradient_matches_finite_differences(gripper):
    """On the gripper (mimic scissor joint, RPY base), d_dq equals finite differences."""
    rng = np.random.default_rng(2)
    checked = 0
    for q in gripper_configurations(gripper, 3, seed=3):
        links, points = [], []
        for link in range(gripper.num_links):
            idx, _ = gripper.points_within(q, link, 0.006)
            idx = rng.permutation(idx)[:15]
            links.append(np.full(idx.size, link))
            points.append(idx)
        links, points = np.concatenate(links), np.concatenate(points)
        _, d_dq = gripper.distances(q, links, points)
        ok = smooth_pairs(gripper, q, links, points)
        fd = finite_difference_dq(gripper, q, links[ok], points[ok])
        np.testing.assert_allclose(d_dq[ok], fd, atol=2e-6)
        checked += ok.sum()
    assert checked > 50


def test_model_paths_known():
    """The gripper test inputs point at the project's model files."""
    assert GRIPPER_URDF.name == "gripper.urdf" and WINEGLASS_OBJ.suffix == ".obj"


@requires_gripper
def test_wineglass_cloud_normals_outward(gripper):
    """On the thin-walled wine glass, stepping 0.2 mm along a normal leaves the solid, against it enters."""
    import igl

    from sipcc_drake.geometry import load_mesh

    glass = load_mesh(WINEGLASS_OBJ)
    V, F = np.asarray(glass.vertices, float), np.asarray(glass.faces, np.int64)
    cloud = gripper.cloud_W  # built at the world origin: object frame = world
    rng = np.random.default_rng(4)
    pick = rng.choice(len(cloud), 2000, replace=False)
    p, n = cloud.points[pick], cloud.normals[pick]
    winding = igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_WINDING_NUMBER  # not the SDF's own sign test
    outside = igl.signed_distance(p + 2e-4 * n, V, F, sign_type=winding)[0]
    inside = igl.signed_distance(p - 2e-4 * n, V, F, sign_type=winding)[0]
    assert np.all(outside > 0)
    assert np.mean(inside < 0) > 0.98


def test_nearest_points_remembered_answers(toy, monkeypatch):
    """Repeated nearest_points queries (served from memory, also past its capacity) give the
    k nearest set of a fresh query, whatever the caller did to an earlier answer."""
    from sipcc_drake.geometry.recent import RecentResults

    distance, _ = toy
    monkeypatch.setattr(distance.grid, "_nearest_memo", RecentResults(3))
    p = distance.cloud_W.points
    for point in [5, 9, 5, 12, 40, 77, 5, 9, 9]:
        idx, d2 = distance.nearest_points(point, 50)
        d2_all = np.einsum("ij,ij->i", p - p[point], p - p[point])
        assert_k_smallest(idx, d2_all, 50, SQUARED_DISTANCE_ATOL)
        np.testing.assert_allclose(d2, d2_all[idx], rtol=0, atol=SQUARED_DISTANCE_ATOL)
        idx[:] = -1  # the caller owns what it got
        d2[:] = np.nan
    assert len(distance.grid._nearest_memo) == 3


def test_positions_in_cloud_order_name_the_same_points(toy):
    """nearest_positions are nearest_points through cloud_order, and points_in_link_frame by
    position equals it by cloud index, row for row."""
    distance, _ = toy
    q = next(toy_configurations(1, seed=7))
    pos, d2 = distance.nearest_positions(21, 60)
    idx, d2_idx = distance.nearest_points(21, 60)
    np.testing.assert_array_equal(distance.cloud_order[pos], idx)
    np.testing.assert_array_equal(d2, d2_idx)
    assert np.array_equal(np.sort(distance.cloud_order), np.arange(len(distance.cloud_W)))
    for link in range(distance.num_links):
        np.testing.assert_array_equal(
            distance.points_in_link_frame(q, link, positions=pos), distance.points_in_link_frame(q, link, idx)
        )
