"""The exchange step of Algorithm 1 (lines 5-7): which index points stay, which new ones join.

A point stays while it carries force or is near (ExchangeSettings: the paper's text, read over
Algorithm 1 line 5's AND). A new point joins only at least ``min_index_separation`` from the
points already in the set and from the new points before it: nearly equal rows make the MPCC
degenerate.
"""

from __future__ import annotations

import numpy as np

from sipcc_drake.sipcc.evaluation import PointEvaluation
from sipcc_drake.sipcc.problem import SipccProblem
from sipcc_drake.sipcc.settings import ExchangeSettings


def kept_points(problem: SipccProblem, ev: PointEvaluation, settings: ExchangeSettings) -> np.ndarray:
    """(N,) bool: which y_i of ev survive the exchange: near OR loaded."""
    near = ev.g <= settings.distance_threshold
    if not problem.force_dim:
        return near
    return near | (ev.normal_forces(problem) >= settings.force_threshold)


def separated(
    problem: SipccProblem, existing: np.ndarray, candidates: np.ndarray, separation: float
) -> np.ndarray:
    """The candidates at least ``separation`` from the existing points and from each other, in order."""
    if len(candidates) == 0 or separation <= 0:
        return candidates
    survivors = np.arange(len(candidates))
    if len(existing):
        far = problem.index_distance(candidates, existing).min(axis=1) >= separation
        survivors = np.flatnonzero(far)
    if len(survivors) > 1:  # then greedily, in order, apart from each other
        among = problem.index_distance(candidates[survivors], candidates[survivors])
        chosen: list[int] = []
        for j in range(len(survivors)):
            if not chosen or np.all(among[j, chosen] >= separation):
                chosen.append(j)
        survivors = survivors[chosen]
    return candidates[survivors]
