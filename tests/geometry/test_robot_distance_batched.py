"""RobotObjectDistance's batched path (packed SDFs, per-body Jacobians cached per q) agrees with the
per-link reference: one SDF call and one CalcJacobianTranslationalVelocity per link.

The two paths change frames with different products (numpy's stacked matmul against a 2-D one
through OpenBLAS), which round differently on some CPUs: values agree to DISTANCE_ATOL (1e-15 m),
not bit for bit (tests/tolerances.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_helpers import gripper_glass_distance, requires_gripper, toy_sphere_distance
from pydrake.multibody.tree import JacobianWrtVariable
from tolerances import DISTANCE_ATOL, assert_selection

from sipcc_drake.errors import InputError


def reference_distances(distance, q, links, points):
    """d (N,) and d_dq (N, nq) computed link by link on a fresh context."""
    plant = distance.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    d = np.empty(links.size)
    d_dq = np.zeros((links.size, q.size))
    for link in np.unique(links):
        sel = np.flatnonzero(links == link)
        body = distance.bodies[link]
        X_WB = plant.EvalBodyPoseInWorld(context, body)
        X_WG = X_WB.multiply(distance.X_BG[link])
        p_W = distance.cloud_W.points[points[sel]]
        R_WG = X_WG.rotation().matrix()
        dl, g_G = distance.sdfs[link].distance_and_gradient((p_W - X_WG.translation()) @ R_WG)
        p_BP = (p_W - X_WB.translation()) @ X_WB.rotation().matrix()
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kQDot, body.body_frame(), p_BP.T,
            plant.world_frame(), plant.world_frame(),
        ).reshape(sel.size, 3, q.size)
        d[sel] = dl
        d_dq[sel] = -np.einsum("mk,mkq->mq", g_G @ R_WG.T, J)
    return d, d_dq


def mixed_pairs(distance, q, rng, per_link=12):
    """Pairs over all links: points near each link (inside and outside its grid) plus random ones."""
    links, points = [], []
    for link in range(distance.num_links):
        near, _ = distance.points_within(q, link, 0.01)
        pick = np.concatenate([rng.permutation(near)[:per_link], rng.integers(0, len(distance.cloud_W), 3)])
        links.append(np.full(pick.size, link))
        points.append(pick)
    order = rng.permutation(sum(p.size for p in points))
    return np.concatenate(links)[order], np.concatenate(points)[order]


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return toy_sphere_distance(tmp_path_factory.mktemp("toy_batched"))[0]


@pytest.fixture(scope="module")
def gripper(tmp_path_factory):
    return gripper_glass_distance(tmp_path_factory.mktemp("cache_batched"))


def check_against_reference(distance, configurations, rng):
    for q in configurations:
        links, points = mixed_pairs(distance, q, rng)
        d, d_dq = distance.distances(q, links, points)
        d_ref, d_dq_ref = reference_distances(distance, q, links, points)
        np.testing.assert_allclose(d, d_ref, rtol=0, atol=DISTANCE_ATOL)
        d_only = distance.distances_only(q, links, points)
        np.testing.assert_allclose(d_only, d_ref, rtol=0, atol=DISTANCE_ATOL)
        # gradients sum a Jacobian product per pair: 1e-13 is a few hundred ulps of their O(1) entries
        np.testing.assert_allclose(d_dq, d_dq_ref, rtol=0, atol=1e-13)
        assert np.abs(d_dq_ref).max() > 0.1  # the check is not vacuous


def test_toy_batched_equals_reference(toy):
    """On the toy hand (RPY base, offset mesh), values agree with the per-link ones to 1e-15 m,
    gradients to 1e-13."""
    rng = np.random.default_rng(0)
    qs = [np.r_[rng.uniform(-1.2, 1.2, 3), rng.uniform(-0.03, 0.03, 3) + [0, 0, 0.03], rng.uniform(-1, 1)]
          for _ in range(5)]
    check_against_reference(toy, qs, rng)


def test_cached_jacobians_follow_q(toy):
    """Alternating configurations (and the same q twice) give the values of a fresh evaluation each time."""
    rng = np.random.default_rng(1)
    q1 = np.r_[0.2, -0.3, 0.4, 0.01, -0.01, 0.03, 0.5]
    q2 = q1 + 0.05
    links, points = mixed_pairs(toy, q1, rng)
    first = [reference_distances(toy, q, links, points) for q in (q1, q2)]
    for q, (d_ref, d_dq_ref) in [(q1, first[0]), (q1, first[0]), (q2, first[1]), (q1, first[0])]:
        toy.distances_only(q, links[:3], points[:3])  # a value-only call at q first
        d, d_dq = toy.distances(q, links, points)
        np.testing.assert_allclose(d, d_ref, rtol=0, atol=DISTANCE_ATOL)
        np.testing.assert_allclose(d_dq, d_dq_ref, rtol=0, atol=1e-13)
    # a subset of links at q2 first, then all links at q2: the other bodies' Jacobians are computed then
    toy.distances(q2, np.zeros(2, int), points[:2])
    d, d_dq = toy.distances(q2, links, points)
    np.testing.assert_allclose(d_dq, first[1][1], rtol=0, atol=1e-13)


def test_remembered_pair_sets_follow_their_contents(toy):
    """Cycling through more pair sets than are remembered, and reusing a caller's arrays with
    new contents, gives the fresh reference values each time; bad pairs still raise."""
    import sipcc_drake.geometry.robot_distance as robot_distance

    rng = np.random.default_rng(4)
    q1 = np.r_[0.2, -0.3, 0.4, 0.01, -0.01, 0.03, 0.5]
    sets = [mixed_pairs(toy, q1, rng, per_link=4 + i) for i in range(robot_distance._PAIR_MEMO + 2)]
    for trial in range(2):
        for i, (links, points) in enumerate(sets):
            q = q1 + 0.01 * (trial + i)
            d_ref, d_dq_ref = reference_distances(toy, q, links, points)
            d, d_dq = toy.distances(q, links, points)
            np.testing.assert_allclose(d, d_ref, rtol=0, atol=DISTANCE_ATOL)
            np.testing.assert_allclose(d_dq, d_dq_ref, rtol=0, atol=1e-13)
            d_only = toy.distances_only(q, links, points)
            np.testing.assert_allclose(d_only, d_ref, rtol=0, atol=DISTANCE_ATOL)
    links, points = sets[0][0].copy(), sets[0][1].copy()
    toy.distances(q1, links, points)
    points[:] = rng.permutation(points)  # same array objects, new contents
    links[:] = 1 - links
    np.testing.assert_allclose(
        toy.distances(q1, links, points)[0], reference_distances(toy, q1, links, points)[0],
        rtol=0, atol=DISTANCE_ATOL,
    )
    with pytest.raises(InputError):
        toy.distances(q1, links, points + len(toy.cloud_W))


def test_single_link_batch_equals_reference(toy):
    """A large one-link batch (the LSO neighbourhood path) agrees with the per-link reference to 1e-15 m."""
    q = np.r_[0.1, 0.2, -0.3, 0.0, 0.0, 0.03, 0.3]
    points = np.arange(len(toy.cloud_W))
    links = np.ones(points.size, dtype=int)
    np.testing.assert_allclose(
        toy.distances_only(q, links, points), reference_distances(toy, q, links, points)[0],
        rtol=0, atol=DISTANCE_ATOL,
    )


def test_empty_batch(toy):
    """No pairs gives empty arrays of the right shapes."""
    q = np.r_[0.1, 0.2, -0.3, 0.0, 0.0, 0.03, 0.3]
    d, d_dq = toy.distances(q, np.zeros(0, int), np.zeros(0, int))
    assert d.shape == (0,) and d_dq.shape == (0, 7)
    assert toy.distances_only(q, [], []).shape == (0,)


@requires_gripper
def test_gripper_batched_equals_reference(gripper):
    """On the gripper (13 links, mimic joints), batched distances agree with the per-link reference."""
    rng = np.random.default_rng(2)
    plant = gripper.plant
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    start = plant.GetJointByName("base").position_start()
    qs = []
    for _ in range(3):
        q = rng.uniform(np.clip(lower, -1, 1), np.clip(upper, -1, 1))
        q[start : start + 3] = [-np.pi / 2, 0.0, 0.0] + rng.normal(scale=[0.2, 0.2, 0.3])
        q[start + 3 : start + 6] = [0.0, -0.22, 0.2] + rng.normal(scale=0.02, size=3)
        qs.append(q)
    check_against_reference(gripper, qs, rng)


@pytest.mark.parametrize("fixture", ["toy", pytest.param("gripper", marks=requires_gripper)])
def test_all_link_search_equals_brute_force(fixture, request):
    """The all-links search (blocks, cells, points pruned by box distance) finds the brute-force
    points within a distance and the brute-force deepest points, near and far (up to ties within
    DISTANCE_ATOL: the search and link_distances change frames in batches of other sizes)."""
    distance = request.getfixturevalue(fixture)
    rng = np.random.default_rng(5)
    q0 = np.zeros(distance.nq) if fixture == "gripper" else np.r_[0.2, -0.3, 0.4, 0.01, -0.01, 0.03, 0.5]
    if fixture == "gripper":
        start = distance.plant.GetJointByName("base").position_start()
        q0[start : start + 6] = [-np.pi / 2, 0.0, 0.0, 0.0, -0.22, 0.2]
    all_points = np.arange(len(distance.cloud_W))
    links = np.arange(distance.num_links)
    near = 0
    for trial in range(4):
        q = q0 + rng.normal(scale=0.01 + 0.1 * trial, size=q0.size)  # near, then farther away
        distance._last_deepest[:] = 0  # poor seeds
        index, d = distance.deepest_points(q)
        within = distance.points_within_links(q, links[::-1], 0.02)[::-1]
        for link in links:
            brute = distance.link_distances(q, link, all_points)
            assert abs(d[link] - brute.min()) <= DISTANCE_ATOL
            assert abs(brute[index[link]] - d[link]) <= DISTANCE_ATOL
            idx, d_within = within[link]
            assert_selection(idx, brute, 0.02, DISTANCE_ATOL)
            np.testing.assert_allclose(d_within, brute[idx], rtol=0, atol=DISTANCE_ATOL)
            single_idx, single_d = distance.points_within(q, link, 0.02)
            assert_selection(single_idx, brute, 0.02, DISTANCE_ATOL)
            np.testing.assert_allclose(single_d, brute[single_idx], rtol=0, atol=DISTANCE_ATOL)
            # the same points in the same (bucket scan) order, whatever a tie let in or out
            np.testing.assert_array_equal(single_idx[np.isin(single_idx, idx)], idx[np.isin(idx, single_idx)])
            near += idx.size
    assert near > 0  # some links were near the object
