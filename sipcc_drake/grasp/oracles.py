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
        g_star = np.asarray(g_star, dtype=float)
        best = self._best_points(problem, query, links, points)
        chosen_links, chosen_points = [], []
        for link, point, extra in zip(links, points, best):
            chosen_links.append(link)
            chosen_points.append(point)
            if extra is not None and extra != point:
                chosen_links.append(link)
                chosen_points.append(extra)
        return problem.join(np.array(chosen_links, dtype=int), np.array(chosen_points, dtype=int))

    def _best_points(self, problem, query, links, mvo_points) -> list[int | None]:
        """The non-MVO point this oracle adds for each link (None: MVO only)."""
        return [None] * len(links)

    def _balance(
        self, problem: GraspProblem, query: OracleQuery, candidates: np.ndarray,
        positions: np.ndarray | None = None,
    ) -> np.ndarray:
        """-s0_hat . w_N(y) (N,) for the candidate cloud points (zeros when s0 = 0); positions:
        the candidates' positions in the distance's cloud_order, when known (a gather of
        neighbouring rows)."""
        residual = np.asarray(query.balance_residual, dtype=float)
        norm = np.linalg.norm(residual)
        if not norm > 0:
            return np.zeros(len(candidates))
        # take: several times faster than fancy indexing for a (M, 6) gather; a product over
        # the whole cloud costs more than 13 over 2000 candidates
        if positions is not None:
            wrenches = self._normal_wrenches(problem, in_cloud_order=True).take(positions, axis=0)
        else:
            wrenches = self._normal_wrenches(problem).take(candidates, axis=0)
        if residual.size == 6:
            return -(wrenches @ (residual / norm))
        # a robust grasp's S scenario residuals (6 each): a point scores by the scenario it helps
        # most, all of them normalised by the largest residual (one scenario: the plain score)
        per_scenario = residual.reshape(-1, 6)
        largest = float(np.max(np.linalg.norm(per_scenario, axis=1)))
        return np.max(-(wrenches @ per_scenario.T), axis=1) / largest

    def _normal_wrenches(self, problem: GraspProblem, in_cloud_order: bool = False) -> np.ndarray:
        """(P, 6) w_N(y) of every cloud point, computed once per problem (the object is fixed):
        in cloud index order, or in the distance's cloud_order."""
        cached = getattr(self, "_wrench_cache", None)
        if cached is None or cached[0] is not problem:
            # what unit_wrenches gives for the normal column (force -n), for the whole cloud
            cloud = problem.setup.cloud_W
            force = -cloud.normals
            wrenches = np.empty((len(cloud.points), 6))
            wrenches[:, :3] = force
            wrenches[:, 3:] = np.cross(cloud.points - problem.setup.com_W, force)
            cached = self._wrench_cache = [problem, wrenches, None]
        if in_cloud_order:
            if cached[2] is None:
                cached[2] = cached[1].take(problem.setup.distance.cloud_order, axis=0)
            return cached[2]
        return cached[1]

    def _best_of_links(
        self,
        problem: GraspProblem,
        query: OracleQuery,
        links: np.ndarray,
        candidates: list[np.ndarray],
        tie_keys: list[np.ndarray] | None = None,
        positions: list[np.ndarray] | None = None,
        balances: list[np.ndarray] | None = None,
    ) -> list[int]:
        """Per link, the candidate of highest score w1 * balance + w2 * exp(-max(g, 0) / scale)
        (ties: least tie_key, else first), computing signed distances only where a score can
        still win: g >= the distance to the link's bounding box, so w1 * balance + w2 *
        exp(-box distance / scale) bounds each candidate's score. The signed distances of all
        links go through one packed-SDF call per round (the 8 best bounds, then all that may
        beat the best score of those). positions: the candidates' positions in the distance's
        cloud_order, when known. balances: the candidates' balance scores, when known."""
        s = self.settings
        distance = problem.setup.distance
        x = query.x
        if positions is None:
            positions = [None] * len(candidates)
        if balances is None:
            balances = [self._balance(problem, query, c, pos) for c, pos in zip(candidates, positions)]
        prune = s.distance_weight > 0 and np.isfinite(s.distance_weight) and s.distance_scale > 0
        bounds: list[np.ndarray | None] = []
        scores: list[np.ndarray] = []
        first = []  # per link: the candidate positions scored in the first round
        for link, c, pos, balance in zip(links, candidates, positions, balances):
            if prune and len(c) > 8:
                p_G = distance.points_in_link_frame(x, int(link), c, positions=pos)
                box = distance.box_distances_in_link_frame(int(link), p_G)
                bound = s.balance_weight * balance + s.distance_weight * np.exp(
                    -np.maximum(box - _BOX_SLACK, 0.0) / s.distance_scale
                )
                top = np.argpartition(bound, len(bound) - 8)[-8:]
                bounds.append(bound)
                first.append((top, p_G[top]))
            else:
                bounds.append(None)
                p_G = distance.points_in_link_frame(x, int(link), c, positions=pos)
                first.append((np.arange(len(c)), p_G))
            scores.append(np.full(len(c), np.nan))
        self._score_rounds(problem, links, first, balances, scores)
        keeps, second = [], []
        for link, c, bound, score, (top, _) in zip(links, candidates, bounds, scores, first):
            keep = np.arange(len(c))
            if bound is not None:
                best = np.max(score[top])
                if np.isfinite(best):
                    keep = np.flatnonzero(bound >= best - _SCORE_SLACK)
            missing = keep[np.isnan(score[keep])]
            second.append((missing, distance.points_in_link_frame(x, int(link), c[missing])))
            keeps.append(keep)
        self._score_rounds(problem, links, second, balances, scores)
        out = []
        for i, (c, keep, score) in enumerate(zip(candidates, keeps, scores)):
            score = score[keep]
            winners = keep[score == np.max(score)]
            if tie_keys is not None and winners.size > 1:
                winners = winners[np.argsort(tie_keys[i][winners], kind="stable")]
            out.append(int(c[winners[0]]))
        return out

    def _score_rounds(self, problem, links, rounds, balances, scores) -> None:
        """Fill scores[i][positions] for rounds[i] = (positions, their p_G (M, 3)), the signed
        distances of all links in one packed-SDF call."""
        s = self.settings
        sizes = [len(pos) for pos, _ in rounds]
        if not sum(sizes):
            return
        g = problem.setup.distance.field_set.distance(
            np.repeat(np.asarray(links, dtype=np.int64), sizes), np.concatenate([p for _, p in rounds])
        )
        contact = np.exp(-np.maximum(g, 0.0) / s.distance_scale)
        stop = 0
        for (pos, _), balance, score, size in zip(rounds, balances, scores, sizes):
            start, stop = stop, stop + size
            score[pos] = s.balance_weight * balance[pos] + s.distance_weight * contact[start:stop]


class MaximumViolationOracle(_GraspOracle):
    """MVO: each link's closest (or deepest) object point (the solver core's generic form of the
    same rule is sipcc.DeepestPointOracle, named "deepest point")."""

    name = "MVO"


class LocalScoreOracle(_GraspOracle):
    """LSO: per link, the best-scoring point among the cloud points nearest its MVO point."""

    name = "LSO"

    def _best_points(self, problem, query, links, mvo_points):
        k = min(self.settings.lso_neighbourhood, len(problem.setup.cloud_W.points))
        # the k nearest as a set; equal scores go to the point nearest the MVO point
        distance = problem.setup.distance
        near = [distance.nearest_positions(int(p), k) for p in mvo_points]
        order = distance.cloud_order
        return self._best_of_links(
            problem, query, links, [order[pos] for pos, _ in near], tie_keys=[d2 for _, d2 in near],
            positions=[pos for pos, _ in near],
        )


class GlobalScoreOracle(_GraspOracle):
    """GSO: per link, the best-scoring point over the whole cloud."""

    name = "GSO"

    def _best_points(self, problem, query, links, mvo_points):
        everything = np.arange(len(problem.setup.cloud_W.points))
        s = self.settings
        balance = self._balance(problem, query, everything)  # the same for every link
        if not (s.distance_weight > 0 and np.isfinite(s.distance_weight) and s.distance_scale > 0):
            return self._best_of_links(
                problem, query, links, [everything] * len(links), balances=[balance] * len(links)
            )
        # No point is nearer a link than its deepest point, so w1 * balance + w2 * exp(-g* / scale)
        # bounds every score of the link without a transform of the cloud; the best score of
        # a few real candidates (the MVO point, the 8 of best balance) then rules most points out
        # before _best_of_links bounds the rest by their box distances.
        _, g_star = query.deepest if query.deepest is not None else problem.deepest_points(query.x)
        g_star = np.asarray(g_star, dtype=float)
        top = np.argpartition(balance, len(balance) - 8)[-8:] if len(balance) > 8 else everything
        distance = problem.setup.distance
        subsets = []
        for link, mvo in zip(links, mvo_points):
            probe = np.append(top, int(mvo))
            g = distance.field_set.distance(
                np.full(len(probe), int(link)), distance.points_in_link_frame(query.x, int(link), probe)
            )
            known = np.max(s.balance_weight * balance[probe] + s.distance_weight * np.exp(
                -np.maximum(g, 0.0) / s.distance_scale))
            floor = np.exp(-max(float(g_star[link]) - _BOX_SLACK, 0.0) / s.distance_scale)
            bound = s.balance_weight * balance + s.distance_weight * floor
            keep = np.flatnonzero(bound >= known - _SCORE_SLACK)
            subsets.append(keep if keep.size else everything)  # (never empty: the probe's best is in)
        return self._best_of_links(problem, query, links, subsets, balances=[balance[c] for c in subsets])


#: name -> oracle class, in the paper's Table II order (LSO, MVO), then ours (GSO): the one home
#: of the oracle names (the CLIs' --oracle choices, the sweep's modes, the restarts' checks).
ORACLES = {"LSO": LocalScoreOracle, "MVO": MaximumViolationOracle, "GSO": GlobalScoreOracle}
#: The oracle names, in ORACLES' order.
ORACLE_NAMES: tuple[str, ...] = tuple(ORACLES)
#: The oracle of a grasp solve unless told otherwise (the paper's Table I runs: LSO).
DEFAULT_ORACLE = "LSO"


def make_oracle(name: str, settings: OracleSettings = OracleSettings()) -> Oracle:
    """The oracle called ``name`` (case-insensitive: MVO, LSO, GSO)."""
    from sipcc_drake.errors import InputError

    key = str(name).upper()
    if key not in ORACLES:
        raise InputError(f"unknown oracle {name!r}: expected one of {sorted(ORACLES)}")
    return ORACLES[key](settings)
