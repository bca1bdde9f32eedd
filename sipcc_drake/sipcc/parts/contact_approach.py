"""Contact approach: a loop stuck apart from the domain moves toward it (ours).

Apart from every index point no force is admissible, so nothing in the merit rewards a step
toward contact: the MPCC returns a zero step when its index set cannot balance (a hand above a
sphere, every nearest point on its top) or a step the line search rejects (the forces it loads
still apart cost more complementarity than they gain balance). With stay_on_failure the loop
then repeats one iteration until its limit. This part notices the stall (two iterations in a row
that stay at the same x with the same index set and none of its points within contact_distance:
the loop repeats itself), adds the index points' distances to the next MPCCs' objective
(ContactApproachSettings.weight) and takes their step when the line search rejects it but it is
safe: no penetration beyond the success test's tolerance, the extra constraints no worse, the
index set nearer. It ends at the first index point within contact_distance; a run that never
stalls apart, or stalls farther than max_distance off, is unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sipcc_drake.sipcc.parts.base import Iterate, LoopContext, LoopPart, StepOutcome
from sipcc_drake.sipcc.settings import ContactApproachSettings

#: step lengths tried, in order, when the line search rejected an approach step.
_APPROACH_ALPHAS = (1.0, 0.5, 0.25)


class ContactApproach(LoopPart):
    """Approach cost in the MPCC while stalled apart; the approach step taken when safe."""

    name = "contact_approach"

    def __init__(self, settings: ContactApproachSettings) -> None:
        self.settings = settings
        #: True from a repeated stall apart until an index point is within contact_distance.
        self.active = False
        self._outcome: StepOutcome | None = None
        #: (x, Y) of the previous iteration when it stalled apart, else None.
        self._stall: tuple[np.ndarray, np.ndarray] | None = None

    def mpcc_weights(self, k: int) -> dict[str, Any]:
        """The approach weight while approaching."""
        return {"approach_weight": self.settings.weight} if self.active else {}

    def after_line_search(self, ctx: LoopContext, outcome: StepOutcome) -> None:
        """Keep the step for on_acceptance; queue nothing."""
        self._outcome = outcome
        return None

    def on_acceptance(self, ctx: LoopContext, iterate: Iterate) -> Iterate:
        """Start the approach when a stall apart repeats itself; while approaching, take a rejected
        step when safe."""
        s = self.settings
        g = iterate.ev.g
        if g.size and float(g.min()) <= s.contact_distance:
            self.active, self._stall = False, None
            return iterate
        if iterate.passed or iterate.step_norm > s.min_step:
            self._stall = None
            return iterate
        if self.active:
            taken = None if self._outcome is None else self._approach_step(ctx, iterate, self._outcome)
            return iterate if taken is None else taken
        if g.size and float(g.min()) > s.max_distance:
            self._stall = None  # too far off to approach: a wrong start
            return iterate
        previous, self._stall = self._stall, (iterate.x.copy(), iterate.Y.copy())
        self.active = previous is not None and np.array_equal(previous[0], iterate.x) and np.array_equal(
            previous[1], iterate.Y)
        return iterate

    def _approach_step(self, ctx: LoopContext, iterate: Iterate, outcome: StepOutcome) -> Iterate | None:
        """The longest of _APPROACH_ALPHAS along the MPCC's x step, forces kept, that penetrates no
        deeper than the success test allows, keeps the extra constraints no worse and brings the
        index set nearer; None when none does."""
        problem, ev0 = ctx.problem, iterate.ev
        dx = outcome.step.x_d - iterate.x
        norm = float(np.linalg.norm(dx))
        if not norm > self.settings.min_step:
            return None
        near0 = float(ev0.g.min()) if ev0.g.size else np.inf
        extra0 = float(np.abs(ev0.extra).sum())
        for alpha in _APPROACH_ALPHAS:
            x_t = iterate.x + alpha * dx
            ev = ctx.evaluate(problem, x_t, iterate.Y, iterate.Z, ctx.extra)
            penetration = -float(np.minimum(ev.g_star, 0.0).sum())
            nearer = ev.g.size and float(ev.g.min()) < near0
            if (penetration <= ctx.termination.penetration_tolerance and nearer
                    and float(np.abs(ev.extra).sum()) <= extra0):
                metrics, passed = ctx.assess(ev, alpha * norm)
                return Iterate(x_t, iterate.Y, iterate.Z, ev, metrics, passed, alpha * norm)
        return None
