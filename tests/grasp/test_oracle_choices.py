"""The LSO and GSO oracles' fast internals (precomputed normal wrenches, bucketed k-nearest
neighbourhoods, score bounds from link boxes) choose the points of the plain implementation:
score every candidate, take the argmax.

The two compute scores and distances along other paths, which round differently on some CPUs:
a choice is checked up to ties (a point whose plain score is within SCORE_ATOL of the best,
the k nearest within SQUARED_DISTANCE_ATOL; tests/tolerances.py), never for the same bits."""

from __future__ import annotations

import numpy as np
import pytest
from tolerances import SCORE_ATOL, SQUARED_DISTANCE_ATOL, assert_k_smallest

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


def reference_candidates(problem, settings, x, residual, local):
    """Per link: (link, its deepest point, the candidates of its neighbourhood (LSO) or of the
    whole cloud (GSO), their plain scores)."""
    Y_star, _ = problem.deepest_points(x)
    cloud = problem.setup.cloud_W
    out = []
    for link, point in zip(*problem.split(Y_star)):
        if local:
            k = min(settings.lso_neighbourhood, len(cloud.points))
            candidates = np.atleast_1d(cloud.nearest(cloud.points[point], k)).astype(np.int64)
        else:
            candidates = np.arange(len(cloud.points))
        out.append((int(link), int(point), candidates,
                    reference_scores(problem, settings, x, residual, int(link), candidates)))
    return out


def assert_reference_choice(problem, settings, x, residual, local, proposed):
    """proposed (oracle rows) are, per link and in link order, its deepest point and, when that
    is another point, a best-scoring candidate: one whose plain score is within SCORE_ATOL of the
    best (the plain argmax, up to ties)."""
    links, points = problem.split(proposed)
    reference = reference_candidates(problem, settings, x, residual, local)
    assert list(dict.fromkeys(links.tolist())) == [link for link, *_ in reference]
    for link, deepest, candidates, scores in reference:
        mine = points[links == link].tolist()
        assert len(mine) in (1, 2) and mine[0] == deepest, (link, mine, deepest)
        chosen = mine[-1]  # the deepest point itself when the oracle added none
        assert chosen in candidates, f"link {link}: {chosen} is not among its candidates"
        score = scores[np.flatnonzero(candidates == chosen)[0]]
        best = scores.max()
        assert score >= best - SCORE_ATOL, f"link {link}: {chosen} scores {score!r}, the best {best!r}"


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
    """LocalScoreOracle.propose is the plain per-link argmax over each neighbourhood (up to ties)."""
    prepared, problem = case
    oracle = LocalScoreOracle(settings)
    for q, residual in configurations(prepared, 8, seed=0):
        query = OracleQuery(x=q, Y=np.zeros((0, 2)), Z=np.zeros((0, 7)), balance_residual=residual)
        assert_reference_choice(problem, settings, q, residual, True, oracle.propose(problem, query))


def test_gso_chooses_the_reference_points(case):
    """GlobalScoreOracle.propose is the plain per-link argmax over the whole cloud (up to ties)."""
    prepared, problem = case
    settings = OracleSettings()
    oracle = GlobalScoreOracle(settings)
    for q, residual in configurations(prepared, 3, seed=1):
        query = OracleQuery(x=q, Y=np.zeros((0, 2)), Z=np.zeros((0, 7)), balance_residual=residual)
        assert_reference_choice(problem, settings, q, residual, False, oracle.propose(problem, query))


def test_nearest_points_is_the_k_nearest_set(case):
    """nearest_points returns the k nearest (as a set, up to ties) with their squared distances."""
    prepared, _ = case
    distance, cloud = prepared.setup.distance, prepared.setup.cloud_W
    rng = np.random.default_rng(2)
    for point in rng.integers(0, len(cloud), 20):
        for k in (1, 7, 300, 2000):
            idx, d2 = distance.nearest_points(int(point), k)
            d2_all = np.sum((cloud.points - cloud.points[point]) ** 2, axis=1)
            assert_k_smallest(idx, d2_all, k, SQUARED_DISTANCE_ATOL)
            np.testing.assert_allclose(d2, d2_all[idx], rtol=0, atol=SQUARED_DISTANCE_ATOL)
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
