"""Refinement: a nearby x that meets the problem's own success conditions (ours).

When an accepted iterate passes the paper's three tests but not one of the problem's own
conditions (SipccProblem.success_conditions), the problem may know a nearby x that does, with
the index set and forces kept (SipccProblem.refine); it is adopted only when it passes the whole
success test.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sipcc_drake.sipcc.parts.base import Iterate, LoopContext, LoopPart
from sipcc_drake.sipcc.settings import RefinementSettings


class Refinement(LoopPart):
    """The problem's refined x, adopted only when it passes the whole success test."""

    name = "refinement"

    def __init__(self, settings: RefinementSettings) -> None:
        self.settings = settings

    def on_acceptance(self, ctx: LoopContext, iterate: Iterate) -> Iterate:
        """The refined iterate when it passes, else the iterate itself."""
        Z_r, metrics_from = iterate.refine_from or (iterate.Z, iterate.metrics)
        if iterate.passed or not metrics_from.paper_test_passed(ctx.termination):
            return iterate
        x_r = ctx.call(ctx.problem.refine, iterate.x, iterate.Y, Z_r)
        if x_r is None:
            return iterate
        ev_r = ctx.evaluate(ctx.problem, np.asarray(x_r, float), iterate.Y, Z_r, ctx.extra)
        metrics_r, passed_r = ctx.assess(ev_r, iterate.step_norm)
        if not passed_r:
            return iterate
        return dataclasses.replace(iterate, x=ev_r.x, Z=Z_r, ev=ev_r, metrics=metrics_r, passed=True)
