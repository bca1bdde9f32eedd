"""The SIPCC outer loop (paper Algorithm 1): exchange, oracle, MPCC step, merit line search.

One outer iteration k, from the iterate (x_k, Y_k, Z_k):

1. Exchange: keep y_i while z_i[normal] >= z_min OR g(x_k, y_i) <= g_max (see ExchangeSettings).
2. Add the deepest points queued by the previous line search (the g_min rule) and the oracle's
   proposals, each at least min_index_separation from the points already in the set; new z = 0.
3. Build the MPCC with tau_k and solve it from (x_k, Z_k): endpoint (x_d, Z_d).
4. Backtrack on phi = f + mu_k ||v||_1 along (x_d - x_k, Z_d - Z_k); mu_k from eq. (6), doubled.
   If the point taken has min_y g <= g_min, its deepest points join the next index set.
5. Evaluate the success test afresh at the new iterate; stop when it passes.

When the run ends without converging, the best iterate seen (least success-test violation
scaled by the tolerances, then least objective) is returned, the start included.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc.evaluation import (
    NO_DEEPEST,
    ExtraConstraints,
    PointEvaluation,
    evaluate_point,
    merit,
    violation_vector,
    with_deepest,
)
from sipcc_drake.sipcc.mpcc import MpccProgram, build_mpcc, rewarm_mpcc, solve_mpcc
from sipcc_drake.sipcc.oracle import Oracle, OracleQuery
from sipcc_drake.sipcc.polish import polish_forces
from sipcc_drake.sipcc.problem import SipccProblem
from sipcc_drake.sipcc.result import (
    IterationRecord,
    PhaseTimings,
    SipccMetrics,
    SipccResult,
    SipccStatus,
    evaluate_success,
    metrics_from_evaluation,
)
from sipcc_drake.sipcc.settings import (
    ExchangeSettings,
    LineSearchSettings,
    SipccSettings,
    TerminationSettings,
)

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SipccState:
    """The iterate after outer iteration k, handed to the callback.

    x: (n,), Y: (N, p), Z: (N, r); metrics: the success test at (x, Y, Z). guards: (M, p) the
    guard points of outer iteration k's MPCC (SipccSettings.guards; M = 0 when off).
    """

    k: int
    x: np.ndarray
    Y: np.ndarray
    Z: np.ndarray
    metrics: SipccMetrics
    guards: np.ndarray | None = None


class _TimeUp(Exception):
    pass


class _Clock:
    """Phase timings and the wall-clock limit."""

    def __init__(self, limit_s: float) -> None:
        self.start = time.perf_counter()
        self.limit_s = limit_s
        self.timings = PhaseTimings()

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def check(self) -> None:
        if self.elapsed() > self.limit_s:
            raise _TimeUp

    def add(self, phase: str, t0: float) -> float:
        dt = time.perf_counter() - t0
        setattr(self.timings, phase, getattr(self.timings, phase) + dt)
        return dt

    def problem_call(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """fn(*args, **kwargs), its time counted as problem evaluation (inside the current phase)."""
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            self.timings.problem_evaluation += time.perf_counter() - t0


def _dedup(
    problem: SipccProblem, existing: np.ndarray, candidates: np.ndarray, separation: float, limit: int | None
) -> np.ndarray:
    """Candidates at least `separation` from existing points and from each other (in order)."""
    if len(candidates) == 0:
        return candidates
    if separation <= 0:
        return candidates if limit is None else candidates[:limit]
    survivors = np.arange(len(candidates))
    if len(existing):
        far = problem.index_distance(candidates, existing).min(axis=1) >= separation
        survivors = np.flatnonzero(far)
    if len(survivors) > 1:  # then greedily, in order, apart from each other
        among = problem.index_distance(candidates[survivors], candidates[survivors])
        chosen: list[int] = []
        for j in range(len(survivors)):
            if not chosen or np.all(among[j, chosen] >= separation):
                chosen.append(j)
        survivors = survivors[chosen]
    return candidates[survivors[:limit]]


def _validate(
    problem: SipccProblem, x0: np.ndarray, initial: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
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
    return x0, initial


def _kept(problem: SipccProblem, ev: PointEvaluation, ex: ExchangeSettings) -> np.ndarray:
    """(N,) bool: which y_i survive the exchange (see ExchangeSettings.keep_rule)."""
    near = ev.g <= ex.distance_threshold
    if not problem.force_dim:
        return near
    loaded = ev.normal_forces(problem) >= ex.force_threshold
    return (near & loaded) if ex.keep_rule == "loaded_and_near" else (near | loaded)


@dataclass
class _LineSearch:
    x: np.ndarray
    Z: np.ndarray
    ev: PointEvaluation
    merit: float
    mu: float
    alpha: float
    accepted: bool
    backtracks: int
    #: the evaluation of the full step (alpha = 1), where the MPCC wanted to go.
    full_step: PointEvaluation | None = None


def _supported(
    problem: SipccProblem,
    extra: ExtraConstraints,
    term: TerminationSettings,
    ev: PointEvaluation,
    evaluate: Callable[..., PointEvaluation] = evaluate_point,
) -> tuple[np.ndarray, PointEvaluation]:
    """The forces of ev with those at points farther than force_support_distance zeroed.

    The relaxed complementarity leaves small forces at points still apart; they are no contact
    force, so accepted iterates (and with them the success test and the result) keep the forces
    on contacts only.
    """
    Z = ev.Z
    if not problem.force_dim or not math.isfinite(term.force_support_distance) or not len(Z):
        return Z, ev
    apart = ev.g > term.force_support_distance
    if not np.any(apart & (problem.normal_load(Z) > 0)):
        return Z, ev
    Z = Z.copy()
    Z[apart] = 0.0
    return Z, evaluate(problem, ev.x, ev.Y, Z, extra, deepest=(ev.Y_star, ev.g_star))


def _line_search(
    problem: SipccProblem,
    extra: ExtraConstraints,
    ls: LineSearchSettings,
    start: PointEvaluation,
    x_d: np.ndarray,
    Z_d: np.ndarray,
    mu_prev: float,
    evaluate: Callable[..., PointEvaluation] = evaluate_point,
    complete: Callable[[SipccProblem, PointEvaluation], PointEvaluation] = with_deepest,
    evaluate_g: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> _LineSearch:
    """Backtrack from start = (x_k, Y, Z_k) (evaluated with its gradient) towards (x_d, Z_d).

    evaluate / complete / evaluate_g: evaluate_point, with_deepest and problem.constraint_values
    (the loop passes timed versions).
    """
    evaluate_g = evaluate_g or problem.constraint_values
    probes = np.zeros((0, problem.index_dim))
    x, Y, Z = start.x, start.Y, start.Z
    dx, dZ = x_d - x, Z_d - Z
    v_norm = float(np.abs(violation_vector(problem, start, ls.weights)).sum())
    slope = float(start.df_dx @ dx + (start.df_dZ @ dZ.ravel() if dZ.size else 0.0))
    if v_norm > ls.violation_zero:
        mu = max(ls.mu_floor, 2.0 * slope / v_norm)  # eq. (6), right-hand side doubled
    else:
        mu = max(ls.mu_floor, mu_prev)
    phi0 = start.f + mu * v_norm
    alpha, backtracks, full_step = 1.0, 0, None
    tolerance = 1e-12 * max(1.0, abs(phi0))
    while True:
        x_t = x + alpha * dx
        Z_t = np.maximum(Z + alpha * dZ, 0.0)
        if full_step is None:
            ev = full_step = evaluate(problem, x_t, Y, Z_t, extra)
            probes = np.vstack([start.Y_star, full_step.Y_star])
        else:
            # A lower bound of phi before the whole-domain query: the max-violation term is at least
            # the deepest penetration among points already known (Y, the deepest points at x_k and
            # at the full step), since g* <= g(x_t, y) for every y. A trial already worse is rejected.
            cheap = evaluate(problem, x_t, Y, Z_t, extra, deepest=NO_DEEPEST)
            deepest_known = min(0.0, float(cheap.g.min()) if cheap.g.size else 0.0)
            if len(probes):
                deepest_known = min(deepest_known, float(evaluate_g(x_t, probes).min()))
            phi_low = merit(problem, cheap, ls.weights, mu) - mu * ls.weights.max_violation * deepest_known
            if phi_low > phi0 + tolerance:
                if backtracks < ls.max_backtracks:
                    alpha *= ls.shrink
                    backtracks += 1
                    continue
                if ls.stay_on_failure:  # the last trial fails too: keep the iterate
                    return _LineSearch(x, Z, start, phi0, mu, 0.0, False, backtracks, full_step)
            ev = complete(problem, cheap)
        phi = merit(problem, ev, ls.weights, mu)
        if phi <= phi0 + tolerance:
            return _LineSearch(x_t, Z_t, ev, phi, mu, alpha, True, backtracks, full_step)
        probes = np.vstack([probes, ev.Y_star[ev.g_star < 0.0]])  # where this trial penetrated
        if backtracks >= ls.max_backtracks:
            if ls.stay_on_failure:  # no trial decreased the merit: keep the iterate
                return _LineSearch(x, Z, start, phi0, mu, 0.0, False, backtracks, full_step)
            # Algorithm 1 line 28: the last trial is taken anyway
            return _LineSearch(x_t, Z_t, ev, phi, mu, alpha, False, backtracks, full_step)
        alpha *= ls.shrink
        backtracks += 1


def solve_sipcc(
    problem: SipccProblem,
    x0: np.ndarray,
    oracle: Oracle,
    settings: SipccSettings = SipccSettings(),
    *,
    callback: Callable[[IterationRecord, SipccState], bool | None] | None = None,
    initial_index_points: np.ndarray | None = None,
    initial_forces: np.ndarray | None = None,
) -> SipccResult:
    """Run Algorithm 1 from x0 (n,) with the given oracle.

    callback(record, state) runs after every outer iteration; returning True stops the run with
    status "stopped". initial_index_points (M, p) join the first index set (after dedup).
    initial_forces (M, r): with initial_index_points, a warm start: the first iterate is
    (x0, initial_index_points, initial_forces) itself, its points kept or dropped by the exchange.
    Non-convergence is a status in the result, never an exception; Ctrl-C gives "interrupted".
    """
    x, queued = _validate(problem, x0, initial_index_points)
    term, ex, ls = settings.termination, settings.exchange, settings.line_search
    clock = _Clock(term.time_limit_s)
    extra = ExtraConstraints(problem)
    p, r = problem.index_dim, problem.force_dim

    def evaluate(*args: Any, **kwargs: Any) -> PointEvaluation:
        return clock.problem_call(evaluate_point, *args, **kwargs)

    def complete(*args: Any) -> PointEvaluation:
        return clock.problem_call(with_deepest, *args)

    def constraint_values(x_t: np.ndarray, Y_t: np.ndarray) -> np.ndarray:
        return clock.problem_call(problem.constraint_values, x_t, Y_t)

    Y, Z = np.zeros((0, p)), np.zeros((0, r))
    if initial_forces is not None:  # a warm start: the given index set and forces are the iterate
        Z = np.asarray(initial_forces, dtype=float)
        if Z.shape != (len(queued), r):
            raise InputError(
                f"solve_sipcc: initial_forces has shape {Z.shape}; expected ({len(queued)}, {r})")
        Y, queued = queued, np.zeros((0, p))
    ev = evaluate(problem, x, Y, Z, extra)
    metrics, passed = metrics_from_evaluation(problem, ev, term)
    best = (metrics.scaled_violation(term), metrics.objective, x, Y, Z, -1)
    history: list[IterationRecord] = []
    mu_prev = ls.mu_floor
    consecutive_infeasible = infeasible_count = 0
    status, reason, last_mpcc = SipccStatus.MAX_ITERATIONS, "", "none"

    try:
        rho_stage, endpoint_balance = 0, math.inf
        mpcc: MpccProgram | None = None
        radius = settings.mpcc.trust_region
        for k in range(term.max_outer_iterations):
            # ----- exchange, then the g_min points queued by the last line search --------------
            clock.check()
            t0 = time.perf_counter()
            n_before = len(Y)
            keep = _kept(problem, ev, ex)
            Y_kept, Z_kept = Y[keep], Z[keep]
            queued = _dedup(problem, Y_kept, queued, ex.min_index_separation, None)
            Y_base = np.vstack([Y_kept, queued])
            s0 = np.zeros(0)
            if problem.num_aggregate:
                s0 = np.asarray(clock.problem_call(problem.aggregate, x, Y_kept, Z_kept)[0], float).ravel()
            clock.add("exchange", t0)
            # ----- oracle (the deepest points at x are known from the last evaluation) ---------
            clock.check()
            t0 = time.perf_counter()
            query = OracleQuery(x=x, Y=Y_kept, Z=Z_kept, balance_residual=s0, deepest=(ev.Y_star, ev.g_star))
            proposals = np.asarray(oracle.propose(problem, query), float).reshape(-1, p)
            oracle_time = clock.add("oracle", t0)
            t0 = time.perf_counter()
            new = _dedup(problem, Y_base, proposals, ex.min_index_separation, ex.max_new_points)
            n_added = len(queued) + len(new)
            Y_next = np.vstack([Y_base, new])
            Z_next = np.vstack([Z_kept, np.zeros((n_added, r))])
            queued = np.zeros((0, p))
            guards = np.zeros((0, p))
            if settings.guards.enabled:
                guards = np.asarray(clock.problem_call(problem.guard_points, x), float).reshape(-1, p)
                guards = _dedup(problem, Y_next, guards, settings.guards.separation, None)
            clock.add("exchange", t0)

            # ----- MPCC step ---------------------------------------------------------------------
            gate = settings.mpcc.complementarity_elastic_balance_gate
            if k > 0 and (gate is None or endpoint_balance <= gate):
                rho_stage += 1
            elif k > 0 and settings.mpcc.complementarity_elastic_relax and rho_stage > 0:
                rho_stage -= 1  # no balanced force set within the current reach: widen it again
            tau = settings.complementarity.tau(k)
            rho = settings.mpcc.complementarity_weight(rho_stage)
            major = settings.mpcc.major_iterations(k)
            clock.check()
            t0 = time.perf_counter()
            # Over an unchanged index set the last program is re-centred rather than rebuilt.
            same_set = (mpcc is not None and np.array_equal(mpcc.Y, Y_next)
                        and np.array_equal(mpcc.guards, guards))
            if not (same_set and rewarm_mpcc(
                mpcc, x, Z_next, tau, settings.mpcc, major_iterations=major, complementarity_weight=rho,
                trust_region=radius,
            )):
                mpcc = build_mpcc(
                    problem, x, Y_next, Z_next, tau, settings.mpcc, major_iterations=major,
                    complementarity_weight=rho, trust_region=radius, guards=guards,
                )
            clock.add("mpcc_build", t0)
            t0 = time.perf_counter()
            step = solve_mpcc(mpcc, settings.mpcc)
            clock.add("mpcc_solve", t0)
            last_mpcc = f"{step.status} ({step.solver} code {step.info})"
            infeasible = step.status == "infeasible"
            consecutive_infeasible = consecutive_infeasible + 1 if infeasible else 0
            infeasible_count += infeasible

            # ----- line search on the merit ----------------------------------------------------
            clock.check()
            t0 = time.perf_counter()
            if r and problem.num_aggregate:
                # how well the MPCC's own endpoint balances (gates the complementarity penalty)
                s_d = clock.problem_call(problem.aggregate, step.x_d, Y_next, step.Z_d)[0]
                endpoint_balance = float(np.linalg.norm(s_d))
            start = evaluate(
                problem, x, Y_next, Z_next, extra, with_gradient=True, deepest=(ev.Y_star, ev.g_star)
            )
            search = _line_search(
                problem, extra, ls, start, step.x_d, step.Z_d, mu_prev, evaluate=evaluate, complete=complete,
                evaluate_g=constraint_values,
            )
            mu_prev = search.mu
            if radius is not None and settings.mpcc.trust_region_shrink < 1.0:
                if not search.accepted:
                    radius = max(radius * settings.mpcc.trust_region_shrink, settings.mpcc.trust_region_min)
                elif search.alpha == 1.0:
                    radius = min(radius / settings.mpcc.trust_region_shrink, settings.mpcc.trust_region)
            # g_min rule (Alg. 1 lines 22-23): the point is taken either way, so guard whichever is.
            deep = search.ev.g_star <= ls.penetration_limit
            if np.any(deep):
                queued = search.ev.Y_star[deep]
            if ls.queue_full_step_penetration and search.full_step is not None:
                # Where the full step went too deep is where the next MPCC needs index points.
                threshold = ls.full_step_queue_threshold
                if np.any(search.full_step.g_star <= threshold):
                    deep_full = clock.problem_call(
                        problem.violating_points, search.full_step.x, threshold, ls.max_queued_per_group
                    )
                    queued = np.vstack([queued, np.asarray(deep_full, float).reshape(-1, p)])
            step_norm = search.alpha * float(np.linalg.norm(step.x_d - x))
            x, Y, Z, ev = search.x, Y_next, search.Z, search.ev
            Z, ev = _supported(problem, extra, term, ev, evaluate)
            metrics, passed = metrics_from_evaluation(problem, ev, term, step_norm)
            polish = settings.polish
            refinable = (Z, metrics)  # the forces a refinement of x would keep
            if polish.enabled and r and metrics.penetration < term.penetration_tolerance:
                # adopted only when it passes the test and balances better than the iterate
                polished = polish_forces(problem, Y, ev.g, Z, polish.support_distance, polish.gap_weight)
                if polished.success and polished.balance_residual < metrics.balance_residual:
                    ev_p = evaluate(problem, x, Y, polished.Z, extra, deepest=(ev.Y_star, ev.g_star))
                    metrics_p, passed_p = metrics_from_evaluation(problem, ev_p, term, step_norm)
                    if passed_p:
                        Z, ev, metrics, passed = polished.Z, ev_p, metrics_p, True
                    else:
                        refinable = (polished.Z, metrics_p)
            if settings.refinement.enabled and not passed and refinable[1].paper_test_passed(term):
                # only the problem's own conditions failed: try its nearby x with the same Y and Z
                Z_r = refinable[0]
                x_r = clock.problem_call(problem.refine, x, Y, Z_r)
                if x_r is not None:
                    ev_r = evaluate(problem, np.asarray(x_r, float), Y, Z_r, extra)
                    metrics_r, passed_r = metrics_from_evaluation(problem, ev_r, term, step_norm)
                    if passed_r:
                        x, Z, ev, metrics, passed = ev_r.x, Z_r, ev_r, metrics_r, True
            Z_tested = Z
            ls_time = clock.add("line_search", t0)

            # ----- bookkeeping, callback, termination ------------------------------------------
            t0 = time.perf_counter()
            score = (metrics.scaled_violation(term), metrics.objective)
            if score < best[:2]:
                best = (score[0], score[1], x, Y, Z_tested, k)
            record = IterationRecord(
                k=k,
                n_index_before_exchange=n_before,
                n_index_after_exchange=len(Y_kept),
                n_added=n_added,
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
                line_search_time=ls_time,
                step_norm=step_norm,
                n_index=len(Y),
                n_guards=len(guards),
                n_dropped=n_before - len(Y_kept),
                accepted=search.accepted,
                backtracks=search.backtracks,
                objective=metrics.objective,
                max_violation=metrics.max_violation,
                major_iterations_limit=major,
                mpcc_balance_residual=endpoint_balance,
                complementarity_weight=rho if rho is not None else math.nan,
                passed=passed,
            )
            history.append(record)
            logger.info(
                "k=%d N=%d (+%d -%d) mpcc=%s/%d %.3fs alpha=%.3g mu=%.3g f=%.6g pen=%.2e gap=%.2e bal=%.2e",
                k, len(Y), n_added, record.n_dropped, step.status, step.info, step.time_s, search.alpha,
                search.mu, metrics.objective, metrics.penetration, metrics.complementarity_gap,
                metrics.balance_residual,
            )
            logger.debug(
                "k=%d backtracks=%d accepted=%s tau=%.2e step=%.3e queued=%d calls=%d",
                k, search.backtracks, search.accepted, tau, step_norm, len(queued), step.evaluator_calls,
            )
            stop = False
            if callback is not None:
                state = SipccState(k=k, x=x, Y=Y, Z=Z, metrics=metrics, guards=guards)
                stop = callback(record, state) is True
            clock.add("other", t0)
            if passed:
                status, reason = SipccStatus.CONVERGED, f"success test passed at outer iteration {k}"
                break
            if stop:
                status, reason = SipccStatus.STOPPED, f"callback asked to stop after outer iteration {k}"
                break
            limit = term.max_consecutive_infeasible
            if limit is not None and consecutive_infeasible >= limit:
                status = SipccStatus.FAILED
                reason = (
                    f"MPCC infeasible in {consecutive_infeasible} consecutive outer iterations "
                    f"(last: {last_mpcc})"
                )
                break
        else:
            status = SipccStatus.MAX_ITERATIONS
            reason = (
                f"max outer iterations ({term.max_outer_iterations}) reached without passing the success "
                f"test; last MPCC: {last_mpcc}; {infeasible_count} of {len(history)} MPCC solves reported "
                "infeasible"
            )
    except _TimeUp:
        status = SipccStatus.TIME_LIMIT
        reason = (
            f"time limit {term.time_limit_s:g} s reached after {len(history)} outer iterations "
            f"(last MPCC: {last_mpcc})"
        )
    except KeyboardInterrupt:
        status = SipccStatus.INTERRUPTED
        reason = f"interrupted after {len(history)} outer iterations"

    if status is SipccStatus.CONVERGED:
        x_out, Y_out, Z_out, returned = x, Y, Z_tested, len(history) - 1
    else:
        _, _, x_out, Y_out, Z_out, returned = best
    step_norm = history[returned].step_norm if returned >= 0 else math.nan
    final_metrics, final_passed = clock.problem_call(
        evaluate_success, problem, x_out, Y_out, Z_out, term, extra=extra, step_norm=step_norm
    )
    if status is not SipccStatus.CONVERGED and final_passed:
        logger.debug("best iterate passes the success test but the run ended with %s", status.value)
    total = clock.elapsed()
    clock.timings.other += max(0.0, total - clock.timings.total())
    iters = len(history)

    def mean(values: list[int]) -> float:
        return float(np.mean(values)) if values else 0.0

    result = SipccResult(
        status=status,
        reason=reason,
        x=np.array(x_out),
        index_points=np.array(Y_out),
        forces=np.array(Z_out),
        metrics=final_metrics,
        history=history,
        timings=clock.timings,
        total_time_s=total,
        iterations=iters,
        avg_index_before_exchange=mean([h.n_index_before_exchange for h in history]),
        avg_index_after_exchange=mean([h.n_index_after_exchange for h in history]),
        avg_index_points=mean([h.n_index for h in history]),
        returned_iteration=returned,
    )
    logger.info("SIPCC %s after %d iterations in %.3fs: %s", status.value, iters, total, reason)
    return result
