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

#: m, allowance for float32 rounding of SDF grid values below the box distance.
_BOX_SLACK = 1e-6
#: Allowance on score comparisons for the rounding of the bound (scores are O(1)).
_SCORE_SLACK = 1e-9


class _GraspOracle(Oracle):
    def __init__(self, settings: OracleSettings = OracleSettings()) -> None:
        self.settings = settings

    def propose(self, problem: GraspProblem, query: OracleQuery) -> np.ndarray:
        Y_star, g_star = query.deepest if query.deepest is not None else problem.deepest_points(query.x)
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
        contact = np.exp(-np.maximum(g, 0.0) / s.distance_scale)
        return s.balance_weight * self._balance(problem, query, candidates) + s.distance_weight * contact

    def _balance(self, problem: GraspProblem, query: OracleQuery, candidates: np.ndarray) -> np.ndarray:
        """-s0_hat . w_N(y) (N,) for the candidate cloud points (zeros when s0 = 0)."""
        residual = np.asarray(query.balance_residual, dtype=float)
        norm = np.linalg.norm(residual)
        if not norm > 0:
            return np.zeros(len(candidates))
        # take: several times faster than fancy indexing for a (M, 6) gather
        return -(self._normal_wrenches(problem).take(candidates, axis=0) @ (residual / norm))

    def _normal_wrenches(self, problem: GraspProblem) -> np.ndarray:
        """(P, 6) w_N(y) of every cloud point, computed once per problem (the object is fixed)."""
        cached = getattr(self, "_wrench_cache", None)
        if cached is None or cached[0] is not problem:
            # what unit_wrenches gives for the normal column (force -n), for the whole cloud
            cloud = problem.setup.cloud_W
            force = -cloud.normals
            wrenches = np.empty((len(cloud.points), 6))
            wrenches[:, :3] = force
            wrenches[:, 3:] = np.cross(cloud.points - problem.setup.com_W, force)
            cached = self._wrench_cache = (problem, wrenches)
        return cached[1]

    def _best_of(
        self,
        problem: GraspProblem,
        query: OracleQuery,
        link: int,
        candidates: np.ndarray,
        tie_key: np.ndarray | None = None,
    ) -> int:
        """The candidate of highest _scores (ties: least tie_key, else first), computing signed
        distances only where a score can still win: g >= the distance to the link's bounding
        box, so w1 * balance + w2 * exp(-box distance / scale) bounds each candidate's score."""
        s = self.settings
        balance = self._balance(problem, query, candidates)
        keep = np.arange(len(candidates))
        prune = s.distance_weight > 0 and np.isfinite(s.distance_weight) and s.distance_scale > 0
        if prune and len(candidates) > 8:
            distance = problem.setup.distance
            box = distance.link_box_distances(query.x, link, candidates)
            bound = s.balance_weight * balance + s.distance_weight * np.exp(
                -np.maximum(box - _BOX_SLACK, 0.0) / s.distance_scale
            )
            # a first score from the most promising candidates, then all that may beat it
            top = np.argpartition(bound, len(bound) - 8)[-8:]
            scores = np.full(len(candidates), np.nan)
            scores[top] = self._link_scores(problem, query, link, candidates[top], balance[top])
            best = np.max(scores[top])
            if np.isfinite(best):
                keep = np.flatnonzero(bound >= best - _SCORE_SLACK)
            missing = keep[np.isnan(scores[keep])]
            if missing.size:
                scores[missing] = self._link_scores(
                    problem, query, link, candidates[missing], balance[missing]
                )
            scores = scores[keep]
        else:
            scores = self._link_scores(problem, query, link, candidates[keep], balance[keep])
        winners = keep[scores == np.max(scores)]
        if tie_key is not None and winners.size > 1:
            winners = winners[np.argsort(tie_key[winners], kind="stable")]
        return int(candidates[winners[0]])

    def _link_scores(self, problem, query, link, candidates, balance):
        """_scores of candidates (M,) given their balance terms (M,)."""
        s = self.settings
        g = problem.setup.distance.link_distances(query.x, link, candidates)
        contact = np.exp(-np.maximum(g, 0.0) / s.distance_scale)
        return s.balance_weight * balance + s.distance_weight * contact


class MaximumViolationOracle(_GraspOracle):
    """MVO: each link's closest (or deepest) object point."""

    name = "MVO"


class LocalScoreOracle(_GraspOracle):
    """LSO: per link, the best-scoring point among the cloud points nearest its MVO point."""

    name = "LSO"

    def _best_point(self, problem, query, link, mvo_point, g_mvo):
        k = min(self.settings.lso_neighbourhood, len(problem.setup.cloud_W.points))
        # the k nearest as a set; equal scores go to the point nearest the MVO point
        candidates, squared_distance = problem.setup.distance.nearest_points(mvo_point, k)
        return self._best_of(problem, query, link, candidates, tie_key=squared_distance)


class GlobalScoreOracle(_GraspOracle):
    """GSO: per link, the best-scoring point over the whole cloud."""

    name = "GSO"

    def _best_point(self, problem, query, link, mvo_point, g_mvo):
        candidates = np.arange(len(problem.setup.cloud_W.points))
        return self._best_of(problem, query, link, candidates)


ORACLES = {"MVO": MaximumViolationOracle, "LSO": LocalScoreOracle, "GSO": GlobalScoreOracle}


def make_oracle(name: str, settings: OracleSettings = OracleSettings()) -> Oracle:
    """The oracle called ``name`` (case-insensitive: MVO, LSO, GSO)."""
    from sipcc_drake.errors import InputError

    key = str(name).upper()
    if key not in ORACLES:
        raise InputError(f"unknown oracle {name!r}: expected one of {sorted(ORACLES)}")
    return ORACLES[key](settings)
