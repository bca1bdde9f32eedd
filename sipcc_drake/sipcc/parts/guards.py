"""Guard points: g >= 0 without a force where the index set has no point (ours).

A step may pass a link through a thin part of the domain that holds no index point; the line
search would reject it only after the solve. The problem names such points
(SipccProblem.guard_points); those near an index point or an earlier guard are dropped, since
the index point's own row guards there and nearly equal rows make the MPCC degenerate.
"""

from __future__ import annotations

import numpy as np

from sipcc_drake.sipcc.exchange import separated
from sipcc_drake.sipcc.parts.base import LoopContext, LoopPart
from sipcc_drake.sipcc.settings import GuardSettings


class Guards(LoopPart):
    """The problem's guard points, apart from the index set and from each other."""

    name = "guards"

    def __init__(self, settings: GuardSettings) -> None:
        self.settings = settings

    def guard_points(self, ctx: LoopContext, x: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """SipccProblem.guard_points(x), those within separation of Y or of each other dropped."""
        p = ctx.problem.index_dim
        guards = np.asarray(ctx.call(ctx.problem.guard_points, x), float).reshape(-1, p)
        return separated(ctx.problem, Y, guards, self.settings.separation)
