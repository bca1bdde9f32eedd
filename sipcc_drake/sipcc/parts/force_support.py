"""Forces on contacts only: the accepted point's forces at points apart are zeroed (ours).

The relaxed complementarity leaves small forces at points still apart; they are no contact
force, so the success test and the result keep the forces on contacts only.
"""

from __future__ import annotations

import numpy as np

from sipcc_drake.sipcc.evaluation import PointEvaluation
from sipcc_drake.sipcc.parts.base import LoopContext, LoopPart
from sipcc_drake.sipcc.settings import ForceSupportSettings


class ForceSupport(LoopPart):
    """Zero the forces at index points farther than the support distance."""

    name = "force_support"

    def __init__(self, settings: ForceSupportSettings) -> None:
        self.settings = settings

    def before_test(self, ctx: LoopContext, ev: PointEvaluation) -> PointEvaluation:
        """ev re-evaluated with those forces zeroed (ev itself when there are none)."""
        problem, Z = ctx.problem, ev.Z
        if not problem.force_dim or not len(Z):
            return ev
        apart = ev.g > self.settings.distance
        if not np.any(apart & (problem.normal_load(Z) > 0)):
            return ev
        Z = Z.copy()
        Z[apart] = 0.0
        return ctx.evaluate(problem, ev.x, ev.Y, Z, ctx.extra, deepest=(ev.Y_star, ev.g_star))
