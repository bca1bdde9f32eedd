"""What solve_sipcc returns, and the paper's success test (Sec. V) evaluated afresh."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from sipcc_drake.sipcc.evaluation import ExtraConstraints, PointEvaluation, evaluate_point
from sipcc_drake.sipcc.problem import SipccProblem, SuccessCondition
from sipcc_drake.sipcc.settings import TerminationSettings


class SipccStatus(str, Enum):
    """Why the outer loop ended; only CONVERGED means the success test passed."""

    CONVERGED = "converged"
    MAX_ITERATIONS = "max_iterations"
    TIME_LIMIT = "time_limit"
    FAILED = "failed"
    STOPPED = "stopped"
    INTERRUPTED = "interrupted"
    #: the success test passed, but a verification the caller asked for rejected the iterate
    #: (the grasp: the physics hold check); never set by solve_sipcc itself
    REJECTED = "rejected"


@dataclass(frozen=True)
class SipccMetrics:
    """The success-test quantities at one iterate, recomputed from the problem's functions.

    penetration: sum over groups of max(0, -g*) (units of g; grasp: m).
    complementarity_gap: sum_i z_i[normal] * |g(x, y_i)| (units of z*g; grasp: N*m).
    balance_residual: ||s(x, Y, Z)||_1 (units of s), the norm of the paper's code
    (``vectorops.norm_L1`` of the aggregate equality violation) and of its Tables I and II.
    balance_residual_l2: ||s(x, Y, Z)||_2, the norm this project reported before.
    max_violation: the largest single unweighted violation among max(0, -g*) per group,
    max(0, -A_i z_i), |s_j| and the extra-constraint rows.
    extra_violation: sum of the extra-constraint violations (their units).
    min_constraint: min over groups of g* (units of g; negative = penetrating).
    objective: f(x, Y, Z).
    step_norm: alpha * ||dx||_2 of the step that produced the iterate (nan when none).
    conditions: the problem's own success conditions (SipccProblem.success_conditions).
    """

    penetration: float
    complementarity_gap: float
    balance_residual: float
    max_violation: float
    extra_violation: float
    min_constraint: float
    objective: float
    step_norm: float = math.nan
    balance_residual_l2: float = math.nan
    conditions: tuple[SuccessCondition, ...] = ()

    @property
    def conditions_passed(self) -> bool:
        """Every problem-specific condition holds (True when there are none)."""
        return all(c.passed for c in self.conditions)

    def paper_test_passed(self, termination: TerminationSettings) -> bool:
        """The paper's three figures under their tolerances (the problem's own conditions aside)."""
        return (
            self.penetration < termination.penetration_tolerance
            and self.complementarity_gap < termination.complementarity_gap_tolerance
            and self.balance_residual < termination.balance_tolerance
        )

    def failed_conditions(self) -> list[str]:
        """Names of the problem-specific conditions that do not hold."""
        return [c.name for c in self.conditions if not c.passed]

    def scaled_violation(self, termination: TerminationSettings) -> float:
        """Success-test quantities over their tolerances, summed: the best-iterate score."""
        total = (
            self.penetration / termination.penetration_tolerance
            + self.complementarity_gap / termination.complementarity_gap_tolerance
            + self.balance_residual / termination.balance_tolerance
        )
        if math.isfinite(termination.extra_constraint_tolerance):
            total += self.extra_violation / termination.extra_constraint_tolerance
        # each condition counts once it is violated, as much as it is over its limit
        total += sum(min(max(c.ratio - 1.0, 0.0), 1e6) for c in self.conditions)
        return total


def metrics_from_evaluation(
    problem: SipccProblem, ev: PointEvaluation, termination: TerminationSettings, step_norm: float = math.nan
) -> tuple[SipccMetrics, bool]:
    """Success-test metrics of a fresh evaluation and whether the test passes."""
    penetration_per_group = np.maximum(-ev.g_star, 0.0)
    candidates = [
        penetration_per_group,
        np.maximum(-ev.conic, 0.0),
        np.abs(ev.s),
        ev.extra,
    ]
    max_violation = float(max((c.max() for c in candidates if c.size), default=0.0))
    metrics = SipccMetrics(
        penetration=float(penetration_per_group.sum()),
        complementarity_gap=float(np.sum(ev.normal_forces(problem) * np.abs(ev.g))),
        balance_residual=float(np.abs(ev.s).sum()),
        balance_residual_l2=float(np.linalg.norm(ev.s)),
        conditions=tuple(problem.success_conditions(ev.x, ev.Y, ev.Z)),
        max_violation=max_violation,
        extra_violation=float(ev.extra.sum()),
        min_constraint=float(ev.g_star.min()) if ev.g_star.size else math.inf,
        objective=ev.f,
        step_norm=float(step_norm),
    )
    passed = (
        metrics.paper_test_passed(termination)
        and (not math.isfinite(termination.extra_constraint_tolerance)
             or metrics.extra_violation < termination.extra_constraint_tolerance)
        and (not math.isfinite(termination.step_tolerance)
             or (math.isfinite(step_norm) and step_norm <= termination.step_tolerance))
        and metrics.conditions_passed
    )
    return metrics, bool(passed)


def evaluate_success(
    problem: SipccProblem,
    x: np.ndarray,
    Y: np.ndarray,
    Z: np.ndarray,
    termination: TerminationSettings,
    *,
    extra: ExtraConstraints | None = None,
    step_norm: float = math.nan,
) -> tuple[SipccMetrics, bool]:
    """The success test at (x, Y, Z), recomputing g, the deepest points and s from scratch: the
    paper's three figures under their tolerances, and the problem's own success_conditions.

    x: (n,), Y: (N, p), Z: (N, r). ``extra`` measures the problem's extra constraints (built
    from the problem when None). ``step_norm`` only matters when termination.step_tolerance is
    finite. Returns ``(metrics, passed)``.
    """
    if extra is None:
        extra = ExtraConstraints(problem)
    ev = evaluate_point(problem, np.asarray(x, float), np.asarray(Y, float), np.asarray(Z, float), extra)
    return metrics_from_evaluation(problem, ev, termination, step_norm)


@dataclass(frozen=True)
class IterationRecord:
    """One outer iteration k of Algorithm 1 (times in s)."""

    k: int
    n_index_before_exchange: int
    n_index_after_exchange: int
    n_added: int
    merit: float
    mu: float
    alpha: float
    tau: float
    gap: float
    balance_residual: float
    penetration: float
    mpcc_status: str
    mpcc_info: int
    mpcc_time: float
    oracle_time: float
    line_search_time: float
    step_norm: float
    n_index: int = 0
    n_dropped: int = 0
    accepted: bool = True
    backtracks: int = 0
    objective: float = math.nan
    max_violation: float = math.nan
    major_iterations_limit: int = 0
    passed: bool = False
    #: ||s(x_d, Z_d)|| at the MPCC's own endpoint (before line search and force-support cleaning).
    mpcc_balance_residual: float = math.nan
    #: weight rho of the elastic complementarity in this MPCC (nan: none).
    complementarity_weight: float = math.nan
    #: weight of the approach cost in this MPCC (ContactApproachSettings; nan: none).
    approach_weight: float = math.nan
    #: guard points of this MPCC (SipccSettings.guards), beside its n_index index points.
    n_guards: int = 0


@dataclass
class PhaseTimings:
    """Wall-clock seconds spent per phase of the outer loop."""

    oracle: float = 0.0
    exchange: float = 0.0
    mpcc_build: float = 0.0
    mpcc_solve: float = 0.0
    line_search: float = 0.0
    other: float = 0.0
    #: of the phases above (exchange, line search, other), the time inside the problem's own
    #: functions (g, the deepest points, s, f): the problem's work, not the loop's.
    problem_evaluation: float = 0.0

    def total(self) -> float:
        """Sum over the (disjoint) phases; problem_evaluation is part of them."""
        return self.oracle + self.exchange + self.mpcc_build + self.mpcc_solve + self.line_search + self.other


@dataclass
class SipccResult:
    """The outcome of solve_sipcc.

    x: (n,) the returned iterate (the last one when converged, else the best one seen).
    index_points: (N, p) its index set Y; forces: (N, r) its forces Z.
    metrics: the success test re-evaluated at (x, Y, Z).
    """

    status: SipccStatus
    reason: str
    x: np.ndarray
    index_points: np.ndarray
    forces: np.ndarray
    metrics: SipccMetrics
    history: list[IterationRecord] = field(default_factory=list)
    timings: PhaseTimings = field(default_factory=PhaseTimings)
    total_time_s: float = 0.0
    iterations: int = 0
    avg_index_before_exchange: float = 0.0
    avg_index_after_exchange: float = 0.0
    #: mean size of the MPCC's index set (the paper's "Ave Index"; after_exchange is its "Ave Active").
    avg_index_points: float = 0.0
    #: the outer iteration whose iterate is returned (-1: the start).
    returned_iteration: int = -1

    @property
    def converged(self) -> bool:
        """True when the success test passed."""
        return self.status is SipccStatus.CONVERGED

    @property
    def overhead_fraction(self) -> float:
        """Share of the total time spent outside the MPCC solves and the oracle."""
        if self.total_time_s <= 0:
            return 0.0
        return 1.0 - (self.timings.mpcc_solve + self.timings.oracle) / self.total_time_s

    @property
    def loop_fraction(self) -> float:
        """Share of the total time in the loop's own code: outside the MPCC solves, the oracle and
        the problem's functions (what an implementation of Algorithm 1 adds to the problem's work)."""
        if self.total_time_s <= 0:
            return 0.0
        t = self.timings
        return 1.0 - (t.mpcc_solve + t.oracle + t.problem_evaluation) / self.total_time_s

    def summary(self) -> dict[str, Any]:
        """A JSON-friendly digest (no arrays)."""
        return {
            "status": self.status.value,
            "reason": self.reason,
            "iterations": self.iterations,
            "total_time_s": self.total_time_s,
            "metrics": asdict(self.metrics),
            "timings": asdict(self.timings),
            "overhead_fraction": self.overhead_fraction,
            "loop_fraction": self.loop_fraction,
            "avg_index_before_exchange": self.avg_index_before_exchange,
            "avg_index_after_exchange": self.avg_index_after_exchange,
            "avg_index_points": self.avg_index_points,
            "num_index_points": int(len(self.index_points)),
        }
