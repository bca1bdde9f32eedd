"""The LSO and GSO oracles' fast internals (precomputed normal wrenches, bucketed k-nearest
neighbourhoods, score bounds from link boxes) choose exactly the points of the plain
implementation: score every candidate, take the argmax."""

from __future__ import annotations

import numpy as np
import pytest

from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.oracles import GlobalScoreOracle, LocalScoreOracle
from sipcc_drake.grasp.problem import GraspProblem
from sipcc_drake.grasp.settings import OracleSettings
from sipcc_drake.sipcc.oracle import OracleQuery


def reference_scores(problem, settings, x, residual, link, candidates):
    """The plain score of every candidate: distances_only and unit_wrenches of all of them."""
    links = np.full(len(candidates), link)
    g = problem.setup.distance.distances_only(x, links, candidates)
    norm = np.linalg.norm(residual)
    balance = np.zeros(len(candidates))
    if norm > 0:
        wrench = problem.unit_wrenches(problem.join(links, candidates))[:, problem.normal_force_index, :]
        balance = -(wrench @ (residual / norm))
    contact = np.exp(-np.maximum(g, 0.0) / settings.distance_scale)
    return settings.balance_weight * balance + settings.distance_weight * contact


def reference_propose(problem, settings, x, residual, local):
    """Per link: its deepest point, and the best-scoring point of its neighbourhood (LSO) or cloud (GSO)."""
    Y_star, _ = problem.deepest_points(x)
    cloud = problem.setup.cloud_W
    rows = []
    for link, point in zip(*problem.split(Y_star)):
        rows.append((link, point))
        if local:
            k = min(settings.lso_neighbourhood, len(cloud.points))
            candidates = np.atleast_1d(cloud.nearest(cloud.points[point], k)).astype(np.int64)
        else:
            candidates = np.arange(len(cloud.points))
        scores = reference_scores(problem, settings, x, residual, int(link), candidates)
        best = int(candidates[int(np.argmax(scores))])
        if best != point:
            rows.append((link, best))
    return np.array(rows, dtype=float)


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    """The gripper at its close start beside the wine glass (2 mm cloud and SDFs: quick to build)."""
    prepared = prepare_case(
        GraspCase(object="wineglass", start="close", cloud_res=2e-3, sdf_res=2e-3),
        cache_dir=tmp_path_factory.mktemp("cache"),
    )
    return prepared, GraspProblem(prepared.setup, prepared.q_start)


def configurations(prepared, n, seed):
    """The start and configurations moved toward the glass, with random balance residuals."""
    rng = np.random.default_rng(seed)
    names = prepared.setup.scene.q_names()
    lower, upper = prepared.setup.scene.joint_limits()
    for i in range(n):
        q = prepared.q_start.copy()
        if i:
            q = np.clip(q + rng.normal(scale=0.15, size=q.size), lower, upper)
            for axis, name in enumerate(("base_x", "base_y", "base_z")):
                if name in names:
                    q[names.index(name)] = prepared.q_start[names.index(name)] + rng.normal(scale=0.02)
        residual = rng.normal(size=6) * [5, 5, 5, 0.2, 0.2, 0.2]
        if i == 1:
            residual = np.zeros(6)  # no balance term
        yield q, residual


@pytest.mark.parametrize(
    "settings", [OracleSettings(), OracleSettings(distance_scale=0.002, lso_neighbourhood=500)]
)
def test_lso_chooses_the_reference_points(case, settings):
    """LocalScoreOracle.propose equals the plain per-link argmax over each neighbourhood."""
    prepared, problem = case
    oracle = LocalScoreOracle(settings)
    for q, residual in configurations(prepared, 8, seed=0):
        query = OracleQuery(x=q, Y=np.zeros((0, 2)), Z=np.zeros((0, 7)), balance_residual=residual)
        np.testing.assert_array_equal(
            oracle.propose(problem, query), reference_propose(problem, settings, q, residual, local=True)
        )


def test_gso_chooses_the_reference_points(case):
    """GlobalScoreOracle.propose equals the plain per-link argmax over the whole cloud."""
    prepared, problem = case
    settings = OracleSettings()
    oracle = GlobalScoreOracle(settings)
    for q, residual in configurations(prepared, 3, seed=1):
        query = OracleQuery(x=q, Y=np.zeros((0, 2)), Z=np.zeros((0, 7)), balance_residual=residual)
        np.testing.assert_array_equal(
            oracle.propose(problem, query), reference_propose(problem, settings, q, residual, local=False)
        )


def test_nearest_points_is_the_k_nearest_set(case):
    """nearest_points returns the KD-tree's k nearest (as a set) with their squared distances."""
    prepared, _ = case
    distance, cloud = prepared.setup.distance, prepared.setup.cloud_W
    rng = np.random.default_rng(2)
    for point in rng.integers(0, len(cloud), 20):
        for k in (1, 7, 300, 2000):
            idx, d2 = distance.nearest_points(int(point), k)
            expected = np.atleast_1d(cloud.nearest(cloud.points[point], k))
            np.testing.assert_array_equal(np.sort(idx), np.sort(expected))
            np.testing.assert_allclose(d2, np.sum((cloud.points[idx] - cloud.points[point]) ** 2, axis=1))
    idx, _ = distance.nearest_points(0, len(cloud) + 5)  # more than the cloud: all of it
    assert np.array_equal(np.sort(idx), np.arange(len(cloud)))


def test_link_box_distances_bound_the_signed_distances(case):
    """link_box_distances never exceeds link_distances by more than the float32 slack."""
    prepared, _ = case
    distance = prepared.setup.distance
    points = np.arange(0, len(prepared.setup.cloud_W), 7)
    for q, _ in configurations(prepared, 3, seed=3):
        for link in range(distance.num_links):
            box = distance.link_box_distances(q, link, points)
            g = distance.link_distances(q, link, points)
            assert np.all(box >= 0) and np.all(box <= np.maximum(g, 0) + 1e-6)
