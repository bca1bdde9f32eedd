"""The record of one solve_sipcc run: its start checked, the history, the best iterate, the
status and its reason, and the result assembled from them."""

from __future__ import annotations

import logging
import math

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc.clock import PhaseClock
from sipcc_drake.sipcc.evaluation import ExtraConstraints
from sipcc_drake.sipcc.mpcc import MpccStep
from sipcc_drake.sipcc.parts import Iterate, StepOutcome
from sipcc_drake.sipcc.problem import SipccProblem
from sipcc_drake.sipcc.result import (
    IterationRecord,
    SipccMetrics,
    SipccResult,
    SipccStatus,
    evaluate_success,
)
from sipcc_drake.sipcc.settings import TerminationSettings

logger = logging.getLogger("sipcc_drake.sipcc.solver")


def validate_start(
    problem: SipccProblem, x0: np.ndarray, initial: np.ndarray | None, forces: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(x0, Y, Z, queued): x0 as (n,) floats; without forces the initial index points (M, p) are
    queued for the first index set and Y, Z are empty, with forces (a warm start) they are the
    first iterate's Y and Z. InputError naming what is wrong."""
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.shape != (problem.num_variables,):
        raise InputError(f"solve_sipcc: x0 has shape {x0.shape}; expected ({problem.num_variables},)")
    if not np.all(np.isfinite(x0)):
        raise InputError("solve_sipcc: x0 has non-finite entries; expected finite values")
    if initial is None:
        initial = np.zeros((0, problem.index_dim))
    initial = np.asarray(initial, dtype=float)
    if initial.ndim != 2 or initial.shape[1] != problem.index_dim:
        raise InputError(
            f"solve_sipcc: initial_index_points has shape {initial.shape}; expected (M, {problem.index_dim})"
        )
    p, r = problem.index_dim, problem.force_dim
    if forces is None:
        return x0, np.zeros((0, p)), np.zeros((0, r)), initial
    Z = np.asarray(forces, dtype=float)
    if Z.shape != (len(initial), r):
        raise InputError(f"solve_sipcc: initial_forces has shape {Z.shape}; expected ({len(initial)}, {r})")
    return x0, initial, Z, np.zeros((0, p))


def iteration_record(
    outcome: StepOutcome,
    accepted: Iterate,
    *,
    n_before: int,
    n_kept: int,
    n_guards: int,
    major_iterations: int,
    tau: float,
    complementarity_weight: float | None,
    oracle_time: float,
    line_search_time: float,
    queued: int,
    approach_weight: float | None = None,
) -> IterationRecord:
    """The history's row of one outer iteration."""
    step, search, metrics = outcome.step, outcome.search, accepted.metrics
    logger.debug(
        "k=%d backtracks=%d accepted=%s tau=%.2e step=%.3e queued=%d calls=%d", outcome.k,
        search.backtracks, search.accepted, tau, accepted.step_norm, queued, step.evaluator_calls,
    )
    return IterationRecord(
        k=outcome.k,
        n_index_before_exchange=n_before,
        n_index_after_exchange=n_kept,
        n_added=len(outcome.Y) - n_kept,
        merit=search.merit,
        mu=search.mu,
        alpha=search.alpha,
        tau=tau,
        gap=metrics.complementarity_gap,
        balance_residual=metrics.balance_residual,
        penetration=metrics.penetration,
        mpcc_status=step.status,
        mpcc_info=step.info,
        mpcc_time=step.time_s,
        oracle_time=oracle_time,
        line_search_time=line_search_time,
        step_norm=accepted.step_norm,
        n_index=len(accepted.Y),
        n_guards=n_guards,
        n_dropped=n_before - n_kept,
        accepted=search.accepted,
        backtracks=search.backtracks,
        objective=metrics.objective,
        max_violation=metrics.max_violation,
        major_iterations_limit=major_iterations,
        mpcc_balance_residual=outcome.endpoint_balance,
        complementarity_weight=complementarity_weight if complementarity_weight is not None else math.nan,
        approach_weight=approach_weight if approach_weight is not None else math.nan,
        passed=accepted.passed,
    )


class RunRecord:
    """History, best iterate and status of one run; ``result`` assembles the SipccResult."""

    def __init__(self, problem: SipccProblem, termination: TerminationSettings, start_metrics: SipccMetrics,
                 x: np.ndarray, Y: np.ndarray, Z: np.ndarray) -> None:
        self.problem, self.term = problem, termination
        self.history: list[IterationRecord] = []
        self.best = (start_metrics.scaled_violation(termination), start_metrics.objective, x, Y, Z, -1)
        self.last: tuple[np.ndarray, np.ndarray, np.ndarray] = (x, Y, Z)
        self.status, self.reason, self.last_mpcc = SipccStatus.MAX_ITERATIONS, "", "none"
        self.consecutive_infeasible = self.infeasible_count = 0

    def add(self, record: IterationRecord, accepted: Iterate) -> None:
        """Keep the iteration's row and its iterate (the best one so far too)."""
        metrics = accepted.metrics
        self.history.append(record)
        self.last = (accepted.x, accepted.Y, accepted.Z)
        score = (metrics.scaled_violation(self.term), metrics.objective)
        if score < self.best[:2]:
            self.best = (score[0], score[1], accepted.x, accepted.Y, accepted.Z, record.k)
        logger.info(
            "k=%d N=%d (+%d -%d) mpcc=%s/%d %.3fs alpha=%.3g mu=%.3g f=%.6g pen=%.2e gap=%.2e bal=%.2e",
            record.k, record.n_index, record.n_added, record.n_dropped, record.mpcc_status, record.mpcc_info,
            record.mpcc_time, record.alpha, record.mu, metrics.objective, metrics.penetration,
            metrics.complementarity_gap, metrics.balance_residual,
        )

    def finished(self, k: int, passed: bool, stop: bool, step: MpccStep) -> bool:
        """Whether the run ends after outer iteration k, with the status it ends with."""
        self.last_mpcc = f"{step.status} ({step.solver} code {step.info})"
        infeasible = step.status == "infeasible"
        self.consecutive_infeasible = self.consecutive_infeasible + 1 if infeasible else 0
        self.infeasible_count += infeasible
        limit = self.term.max_consecutive_infeasible
        if passed:
            self.status, self.reason = SipccStatus.CONVERGED, f"success test passed at outer iteration {k}"
        elif stop:
            self.status = SipccStatus.STOPPED
            self.reason = f"callback asked to stop after outer iteration {k}"
        elif limit is not None and self.consecutive_infeasible >= limit:
            self.status = SipccStatus.FAILED
            self.reason = (f"MPCC infeasible in {self.consecutive_infeasible} consecutive outer iterations "
                           f"(last: {self.last_mpcc})")
        else:
            return False
        return True

    def out_of_iterations(self) -> None:
        """The loop ran max_outer_iterations without passing."""
        self.status = SipccStatus.MAX_ITERATIONS
        self.reason = (
            f"max outer iterations ({self.term.max_outer_iterations}) reached without passing the success "
            f"test; last MPCC: {self.last_mpcc}; {self.infeasible_count} of {len(self.history)} MPCC solves "
            "reported infeasible"
        )

    def time_up(self) -> None:
        """The time limit passed between phases."""
        self.status = SipccStatus.TIME_LIMIT
        self.reason = (f"time limit {self.term.time_limit_s:g} s reached after {len(self.history)} outer "
                       f"iterations (last MPCC: {self.last_mpcc})")

    def interrupted(self) -> None:
        """Ctrl-C."""
        self.status = SipccStatus.INTERRUPTED
        self.reason = f"interrupted after {len(self.history)} outer iterations"

    def result(self, clock: PhaseClock, extra: ExtraConstraints) -> SipccResult:
        """The result: the last iterate when converged, else the best one, tested afresh."""
        history = self.history
        if self.status is SipccStatus.CONVERGED:
            (x_out, Y_out, Z_out), returned = self.last, len(history) - 1
        else:
            _, _, x_out, Y_out, Z_out, returned = self.best
        step_norm = history[returned].step_norm if returned >= 0 else math.nan
        final_metrics, final_passed = clock.problem_call(
            evaluate_success, self.problem, x_out, Y_out, Z_out, self.term, extra=extra, step_norm=step_norm
        )
        if self.status is not SipccStatus.CONVERGED and final_passed:
            logger.debug("best iterate passes the success test but the run ended with %s", self.status.value)
        total = clock.elapsed()
        clock.timings.other += max(0.0, total - clock.timings.total())

        def mean(values: list[int]) -> float:
            return float(np.mean(values)) if values else 0.0

        result = SipccResult(
            status=self.status,
            reason=self.reason,
            x=np.array(x_out),
            index_points=np.array(Y_out),
            forces=np.array(Z_out),
            metrics=final_metrics,
            history=history,
            timings=clock.timings,
            total_time_s=total,
            iterations=len(history),
            avg_index_before_exchange=mean([h.n_index_before_exchange for h in history]),
            avg_index_after_exchange=mean([h.n_index_after_exchange for h in history]),
            avg_index_points=mean([h.n_index for h in history]),
            returned_iteration=returned,
        )
        logger.info("SIPCC %s after %d iterations in %.3fs: %s", self.status.value, len(history), total,
                    self.reason)
        return result
