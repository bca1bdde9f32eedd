"""Queue where the full step went too deep, not only the accepted point's deepest (ours).

The paper's g_min rule queues the deepest points of the accepted point. When the line search
backtracks, the full step (alpha = 1) shows where the MPCC wanted to go and what it could not
see there; those points join the next index set (FullStepQueueSettings).
"""

from __future__ import annotations

import numpy as np

from sipcc_drake.sipcc.parts.base import LoopContext, LoopPart, StepOutcome
from sipcc_drake.sipcc.settings import FullStepQueueSettings


class FullStepQueue(LoopPart):
    """The full step's violating points, queued for the next index set."""

    name = "full_step_queue"

    def __init__(self, settings: FullStepQueueSettings) -> None:
        self.settings = settings

    def after_line_search(self, ctx: LoopContext, outcome: StepOutcome) -> np.ndarray | None:
        """Up to max_per_group points per group where the full step has g <= threshold."""
        full = outcome.search.full_step
        threshold = self.settings.threshold
        if full is None or not np.any(full.g_star <= threshold):
            return None
        deep = ctx.call(ctx.problem.violating_points, full.x, threshold, self.settings.max_per_group)
        return np.asarray(deep, float).reshape(-1, ctx.problem.index_dim)
