"""The grasp oracles of paper Sec. IV.D: MVO, LSO and GSO, each run per robot link.

All three add a link's deepest (maximum-violation) point whenever it
penetrates; they differ in the non-penetrating point they pick:
MVO the closest point, LSO the best score among the points nearest the MVO
point, GSO the best score over the whole cloud. The score of a point y is
``w1 * (-s0_hat . w_N(y)) + w2 * exp(-g(x, y) / distance_scale)``, with
w_N(y) the wrench of a unit normal force at y and s0_hat the current balance
residual normalised (so w1 and w2 need not change with the object's mass).
"""

from __future__ import annotations

import numpy as np

from sipcc_drake.grasp.problem import GraspProblem
from sipcc_drake.grasp.settings import OracleSettings
from sipcc_drake.sipcc.oracle import Oracle, OracleQuery


class _GraspOracle(Oracle):
    def __init__(self, settings: OracleSettings = OracleSettings()) -> None:
        self.settings = settings

    def propose(self, problem: GraspProblem, query: OracleQuery) -> np.ndarray:
        Y_star, g_star = problem.deepest_points(query.x)
        links, points = problem.split(Y_star)
        chosen_links, chosen_points = [], []
        for link, point, g in zip(links, points, g_star):
            if g > self.settings.max_link_distance:
                continue
            chosen_links.append(link)
            chosen_points.append(point)
            best = self._best_point(problem, query, int(link), int(point), float(g))
            if best is not None and best != point:
                chosen_links.append(link)
                chosen_points.append(best)
        return problem.join(np.array(chosen_links, dtype=int), np.array(chosen_points, dtype=int))

    def _best_point(self, problem, query, link, mvo_point, g_mvo):
        """The non-MVO point this oracle adds for one link (None: MVO only)."""
        return None

    def _scores(self, problem: GraspProblem, query: OracleQuery, link: int, candidates: np.ndarray):
        """Score of every candidate cloud point for one link (higher is better)."""
        s = self.settings
        links = np.full(len(candidates), link)
        g = problem.setup.distance.distances_only(query.x, links, candidates)
        residual = np.asarray(query.balance_residual, dtype=float)
        norm = np.linalg.norm(residual)
        balance = np.zeros(len(candidates))
        if norm > 0:
            wrench = problem.unit_wrenches(problem.join(links, candidates))[
                :, problem.normal_force_index, :
            ]
            balance = -(wrench @ (residual / norm))
        contact = np.exp(-np.maximum(g, 0.0) / s.distance_scale)
        return s.balance_weight * balance + s.distance_weight * contact


class MaximumViolationOracle(_GraspOracle):
    """MVO: each link's closest (or deepest) object point."""

    name = "MVO"


class LocalScoreOracle(_GraspOracle):
    """LSO: per link, the best-scoring point among the cloud points nearest its MVO point."""

    name = "LSO"

    def _best_point(self, problem, query, link, mvo_point, g_mvo):
        cloud = problem.setup.cloud_W
        k = min(self.settings.lso_neighbourhood, len(cloud.points))
        candidates = np.atleast_1d(cloud.nearest(cloud.points[mvo_point], k)).astype(np.int64)
        scores = self._scores(problem, query, link, candidates)
        return int(candidates[int(np.argmax(scores))])


class GlobalScoreOracle(_GraspOracle):
    """GSO: per link, the best-scoring point over the whole cloud."""

    name = "GSO"

    def _best_point(self, problem, query, link, mvo_point, g_mvo):
        candidates = np.arange(len(problem.setup.cloud_W.points))
        scores = self._scores(problem, query, link, candidates)
        return int(candidates[int(np.argmax(scores))])


ORACLES = {"MVO": MaximumViolationOracle, "LSO": LocalScoreOracle, "GSO": GlobalScoreOracle}


def make_oracle(name: str, settings: OracleSettings = OracleSettings()) -> Oracle:
    """The oracle called ``name`` (case-insensitive: MVO, LSO, GSO)."""
    from sipcc_drake.errors import InputError

    key = str(name).upper()
    if key not in ORACLES:
        raise InputError(f"unknown oracle {name!r}: expected one of {sorted(ORACLES)}")
    return ORACLES[key](settings)
