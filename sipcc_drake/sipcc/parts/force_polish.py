"""Force polishing: the accepted iterate's forces re-solved by a convex QP at its fixed x (ours).

The MPCC's forces come from an iteration-limited nonconvex solve; at a fixed x with a linear
aggregate the best forces are a convex QP (sipcc/polish.py). The polished forces are adopted
only when the iterate then passes the success test; when they balance better but do not pass,
they are what a refinement of x starts from.
"""

from __future__ import annotations

import dataclasses

from sipcc_drake.sipcc.parts.base import Iterate, LoopContext, LoopPart
from sipcc_drake.sipcc.polish import polish_forces
from sipcc_drake.sipcc.settings import ForcePolishSettings


class ForcePolish(LoopPart):
    """Polished forces adopted when they pass; offered to the refinement when they only balance better."""

    name = "force_polish"

    def __init__(self, settings: ForcePolishSettings) -> None:
        self.settings = settings

    def on_acceptance(self, ctx: LoopContext, iterate: Iterate) -> Iterate:
        """The iterate with polished forces when they pass the test."""
        problem, term = ctx.problem, ctx.termination
        if not problem.force_dim or not iterate.metrics.penetration < term.penetration_tolerance:
            return iterate
        ev = iterate.ev
        polished = polish_forces(
            problem, iterate.Y, ev.g, iterate.Z, self.settings.support_distance, self.settings.gap_weight,
            x=iterate.x,
        )
        if not (polished.success and polished.balance_residual < iterate.metrics.balance_residual):
            return iterate
        ev_p = ctx.evaluate(
            problem, iterate.x, iterate.Y, polished.Z, ctx.extra, deepest=(ev.Y_star, ev.g_star)
        )
        metrics_p, passed_p = ctx.assess(ev_p, iterate.step_norm)
        if passed_p:
            return dataclasses.replace(
                iterate, Z=polished.Z, ev=ev_p, metrics=metrics_p, passed=True,
                refine_from=(polished.Z, metrics_p),
            )
        return dataclasses.replace(iterate, refine_from=(polished.Z, metrics_p))
