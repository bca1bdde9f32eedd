"""The grasp oracles (paper Sec. IV.D): what MVO, LSO and GSO propose, and make_oracle."""

from __future__ import annotations

import numpy as np
import pytest

from sipcc_drake.errors import InputError
from sipcc_drake.grasp import GlobalScoreOracle, LocalScoreOracle, MaximumViolationOracle, make_oracle
from sipcc_drake.grasp.friction import force_directions
from sipcc_drake.grasp.settings import OracleSettings
from sipcc_drake.sipcc.oracle import OracleQuery


def queries(prepared, problem, n=3, seed=0):
    """The start, and configurations flexed toward the object, each with a balance residual."""
    rng = np.random.default_rng(seed)
    lower, upper = problem.variable_bounds()
    weight = np.r_[problem.setup.mass * problem.setup.gravity_W, np.zeros(3)]  # nothing held yet
    for i in range(n):
        q = prepared.q_start.copy()
        if i:
            q[6:] = np.clip(q[6:] + rng.uniform(0, 0.6, q.size - 6), lower[6:], upper[6:])
            q[3] += rng.uniform(0.0, 0.02)  # toward the object (the palm approaches along +x)
        residual = weight if i != 1 else weight + rng.normal(size=6)
        yield OracleQuery(x=q, Y=np.zeros((0, 2)), Z=np.zeros((0, 7)), balance_residual=residual)


def by_link(problem, rows):
    links, points = problem.split(rows)
    out = {}
    for link, point in zip(links, points):
        out.setdefault(int(link), []).append(int(point))
    return out


def score(problem, settings, q, residual, link, points):
    """The documented score w1 * (-s0_hat . w_N(y)) + w2 * exp(-max(g, 0) / scale), computed from scratch."""
    setup = problem.setup
    p = setup.cloud_W.points[points]
    push = force_directions(setup.cloud_W.normals[points], problem.num_edges)[:, -1]
    wrench = np.hstack([push, np.cross(p - setup.com_W, push)])
    s_hat = residual / np.linalg.norm(residual)
    g = setup.distance.distances_only(q, np.full(len(points), link), np.asarray(points))
    return settings.balance_weight * -(wrench @ s_hat) + settings.distance_weight * np.exp(
        -np.maximum(g, 0) / settings.distance_scale
    )


def test_make_oracle_names_are_case_insensitive():
    """make_oracle maps MVO, LSO and GSO (any case) to their classes and passes the settings on."""
    settings = OracleSettings(lso_neighbourhood=123)
    assert isinstance(make_oracle("mvo"), MaximumViolationOracle)
    assert isinstance(make_oracle("Lso", settings), LocalScoreOracle)
    assert make_oracle("LSO", settings).settings.lso_neighbourhood == 123
    assert isinstance(make_oracle("GSO"), GlobalScoreOracle)


@pytest.mark.parametrize("name", ["XYZ", "", "LSO2"])
def test_make_oracle_rejects_unknown_names_listing_the_choices(name):
    """An unknown oracle name raises InputError that names it and lists GSO, LSO, MVO."""
    with pytest.raises(InputError) as info:
        make_oracle(name)
    assert repr(name) in str(info.value)
    assert all(choice in str(info.value) for choice in ("GSO", "LSO", "MVO"))


def test_mvo_returns_each_links_deepest_point(coarse_glass):
    """MVO proposes exactly one point per link: that link's deepest (closest) cloud point."""
    prepared, problem = coarse_glass
    oracle = MaximumViolationOracle()
    for query in queries(prepared, problem):
        rows = oracle.propose(problem, query)
        Y_star, g_star = problem.deepest_points(query.x)
        links, points = problem.split(rows)
        for proposed, deepest in zip((links, points), problem.split(Y_star)):
            np.testing.assert_array_equal(proposed, deepest)  # link and cloud-point ids
        assert sorted(links.tolist()) == list(range(problem.setup.num_links))
        all_points = np.arange(len(problem.setup.cloud_W.points))
        for link, point in zip(links[:4], points[:4]):  # brute force on a few links
            g = problem.setup.distance.link_distances(query.x, int(link), all_points)
            assert g[point] == pytest.approx(g.min(), abs=1e-12)


def test_lso_keeps_the_mvo_point_and_picks_within_the_neighbourhood(coarse_glass):
    """LSO proposes each link's deepest point plus at most one point from the k cloud points nearest it."""
    prepared, problem = coarse_glass
    settings = OracleSettings()
    assert settings.lso_neighbourhood == 2000  # the paper's neighbourhood
    cloud = problem.setup.cloud_W
    assert len(cloud.points) > 3 * settings.lso_neighbourhood  # the neighbourhood is a real restriction
    oracle = LocalScoreOracle(settings)
    extra = 0
    for query in queries(prepared, problem):
        proposed = by_link(problem, oracle.propose(problem, query))
        Y_star, _ = problem.deepest_points(query.x)
        for link, mvo in zip(*problem.split(Y_star)):
            points = proposed[int(link)]
            assert points[0] == mvo and len(points) <= 2
            if len(points) == 2:
                extra += 1
                neighbourhood = np.atleast_1d(cloud.nearest(cloud.points[mvo], settings.lso_neighbourhood))
                assert points[1] in set(neighbourhood.tolist())
                scores = score(problem, settings, query.x, query.balance_residual, int(link), neighbourhood)
                chosen = score(problem, settings, query.x, query.balance_residual, int(link), [points[1]])[0]
                assert chosen >= scores.max() - 1e-9
    assert extra > 0


def test_gso_scores_at_least_as_well_as_lso(coarse_glass):
    """GSO searches the whole cloud: its extra point per link scores best overall, so no worse than LSO's."""
    prepared, problem = coarse_glass
    settings = OracleSettings()
    lso, gso = LocalScoreOracle(settings), GlobalScoreOracle(settings)
    all_points = np.arange(len(problem.setup.cloud_W.points))
    for query in queries(prepared, problem, n=2, seed=1):
        local, global_ = (
            by_link(problem, lso.propose(problem, query)),
            by_link(problem, gso.propose(problem, query)),
        )
        assert local.keys() == global_.keys()
        for link in list(global_)[:5]:
            assert global_[link][0] == local[link][0]  # the same deepest point first
            best = lambda pts: score(problem, settings, query.x, query.balance_residual, link, pts).max()  # noqa: E731
            assert best(global_[link]) >= best(local[link]) - 1e-9
            assert (
                best(global_[link])
                >= score(problem, settings, query.x, query.balance_residual, link, all_points).max() - 1e-9
            )


@pytest.mark.parametrize("weights", [(1.0, 0.3, 0.01), (0.5, 3.0, 0.003), (2.0, 1.0, 0.05)])
def test_gso_finds_the_best_score_of_the_whole_cloud_for_every_link(coarse_glass, weights):
    """However the terms are weighted, GSO's extra point per link has the best score over the whole cloud
    (its pruning by the deepest point and by box distances drops no winner)."""
    prepared, problem = coarse_glass
    w1, w2, scale = weights
    settings = OracleSettings(balance_weight=w1, distance_weight=w2, distance_scale=scale)
    gso = GlobalScoreOracle(settings)
    all_points = np.arange(len(problem.setup.cloud_W.points))
    for query in queries(prepared, problem, n=3, seed=2):
        proposed = by_link(problem, gso.propose(problem, query))
        for link, points in proposed.items():
            everything = score(problem, settings, query.x, query.balance_residual, link, all_points)
            assert score(problem, settings, query.x, query.balance_residual, link, points).max() >= (
                everything.max() - 1e-9)


def test_the_two_maximum_violation_oracles_have_distinct_names():
    """The core's generic MVO and the grasp's MVO are told apart by class and by name; the grasp's
    keeps the name "MVO" that the CLI's --oracle and the result JSON use."""
    from sipcc_drake.sipcc import DeepestPointOracle

    assert DeepestPointOracle.name != MaximumViolationOracle.name == "MVO"
    assert make_oracle("MVO").name == "MVO"
