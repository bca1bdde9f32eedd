"""What a departure from Algorithm 1 sees, and the fixed points of the loop where it acts.

A part overrides only the hooks it needs; every hook of the base does nothing, so the loop with
no parts is the paper's algorithm. The hooks, in the order the loop calls them in one outer
iteration k:

1. ``guard_points``: on the index set, points where the MPCC must keep g >= 0 with no force;
2. ``mpcc_weights``: for the MPCC, extra build arguments (e.g. the complementarity weight);
3. ``after_line_search``: with the step and the line search's outcome, points to queue for
   the next index set (the g_min rule's own queue is the paper's and stays in the loop);
4. ``before_test``: the accepted point's evaluation, possibly replaced (forces cleaned);
5. ``on_acceptance``: the accepted iterate with its success test, possibly replaced (forces
   polished, x refined); the loop's verdict is the last one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sipcc_drake.sipcc.evaluation import ExtraConstraints, PointEvaluation
from sipcc_drake.sipcc.line_search import LineSearchOutcome
from sipcc_drake.sipcc.mpcc import MpccStep
from sipcc_drake.sipcc.problem import SipccProblem
from sipcc_drake.sipcc.result import SipccMetrics, metrics_from_evaluation
from sipcc_drake.sipcc.settings import TerminationSettings


@dataclass(frozen=True)
class LoopContext:
    """The problem and the loop's timed evaluators, shared by every part of one run.

    evaluate: evaluate_point(problem, x, Y, Z, extra, ...), its time counted as the problem's.
    call: call(fn, *args) runs a problem function, its time counted as the problem's.
    """

    problem: SipccProblem
    extra: ExtraConstraints
    termination: TerminationSettings
    evaluate: Callable[..., PointEvaluation]
    call: Callable[..., Any]

    def assess(self, ev: PointEvaluation, step_norm: float) -> tuple[SipccMetrics, bool]:
        """The success test of an evaluated iterate."""
        return metrics_from_evaluation(self.problem, ev, self.termination, step_norm)


@dataclass(frozen=True)
class Iterate:
    """The iterate the line search accepted, evaluated, with its success test.

    refine_from: the forces (and their metrics) a refinement of x would keep: the iterate's own,
    or the polished ones when polishing balanced better but did not pass the test.
    """

    x: np.ndarray
    Y: np.ndarray
    Z: np.ndarray
    ev: PointEvaluation
    metrics: SipccMetrics
    passed: bool
    step_norm: float
    refine_from: tuple[np.ndarray, SipccMetrics] | None = None


@dataclass(frozen=True)
class StepOutcome:
    """Outer iteration k's MPCC step and line search, for the parts acting after it.

    Y: the MPCC's index set. endpoint_balance: ||s(x_d, Y, Z_d)||_2 at the MPCC's endpoint
    (inf when the problem has no forces or no aggregate).
    """

    k: int
    Y: np.ndarray
    step: MpccStep
    search: LineSearchOutcome
    endpoint_balance: float = math.inf


class LoopPart:
    """A departure from Algorithm 1; see the module docstring for when each hook runs."""

    #: the part's name in logs and in the result's settings.
    name = "part"

    def guard_points(self, ctx: LoopContext, x: np.ndarray, Y: np.ndarray) -> np.ndarray | None:
        """(M, p) points where the MPCC around x asks g >= 0 without a force; None = none."""
        return None

    def mpcc_weights(self, k: int) -> dict[str, Any]:
        """Keyword arguments of build_mpcc / rewarm_mpcc for outer iteration k."""
        return {}

    def after_line_search(self, ctx: LoopContext, outcome: StepOutcome) -> np.ndarray | None:
        """(M, p) points to queue for the next index set; None = none."""
        return None

    def before_test(self, ctx: LoopContext, ev: PointEvaluation) -> PointEvaluation:
        """The accepted point's evaluation, or one that replaces it (same x and Y)."""
        return ev

    def on_acceptance(self, ctx: LoopContext, iterate: Iterate) -> Iterate:
        """The accepted iterate, or one that replaces it."""
        return iterate
