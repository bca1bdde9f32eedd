"""Elastic complementarity: a force may appear before its contact, at a cost (ours).

The MPCC's relaxed complementarity g_i z_i <= tau forbids force at a point still apart once tau
is small, so a robot whose index set cannot balance yet has no reason to move. With an L1 slack
(g_i z_i <= tau + sigma_i, cost rho * sum sigma) such a force costs rho * g * z, which pulls the
robot onto the point. rho tightens stage by stage; with a balance gate a stage is earned only by
an MPCC whose endpoint balances (ElasticComplementaritySettings).
"""

from __future__ import annotations

from typing import Any

from sipcc_drake.sipcc.parts.base import LoopContext, LoopPart, StepOutcome
from sipcc_drake.sipcc.settings import ElasticComplementaritySettings


class ElasticComplementarity(LoopPart):
    """The complementarity weight per MPCC, and its stage advanced (or relaxed) after each step."""

    name = "elastic_complementarity"

    def __init__(self, settings: ElasticComplementaritySettings) -> None:
        self.settings = settings
        self.stage = 0

    def mpcc_weights(self, k: int) -> dict[str, Any]:
        """rho of the current stage."""
        return {"complementarity_weight": self.settings.weight(self.stage)}

    def after_line_search(self, ctx: LoopContext, outcome: StepOutcome) -> None:
        """Advance the stage when the MPCC's endpoint balanced (or no gate); queue nothing."""
        gate = self.settings.balance_gate
        if gate is None or outcome.endpoint_balance <= gate:
            self.stage += 1
        elif self.settings.relax and self.stage > 0:
            self.stage -= 1  # no balanced force set within the current reach: widen it again
        return None
