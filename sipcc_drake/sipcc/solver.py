"""The SIPCC outer loop (paper Algorithm 1): exchange, oracle, MPCC step, merit line search.

One outer iteration k, from the iterate (x_k, Y_k, Z_k):

1. Exchange (lines 5-7): keep y_i while near or loaded (exchange.py); add the deepest points
   queued by the previous line search and the oracle's proposals, apart from the kept; new z = 0.
2. MPCC (lines 8-10): build problem (3) at tau_k and solve it from (x_k, Z_k): endpoint (x_d, Z_d).
3. Line search (lines 11-21, 28): backtrack on phi = f + mu_k ||v||_1 (line_search.py).
4. The g_min rule (lines 22-23): if the point taken has min_y g <= g_min, its deepest points
   join the next index set.
5. The success test (line 29), evaluated afresh at the new iterate; stop when it passes.

Our departures from the paper are parts (sipcc/parts/), called at the fixed points named in
parts/base.py; with none enabled (SipccSettings()) this is the paper's algorithm. When the run
ends without converging, the best iterate seen (least success-test violation scaled by the
tolerances, then least objective) is returned, the start included.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sipcc_drake.sipcc.clock import PhaseClock, TimeUp
from sipcc_drake.sipcc.evaluation import ExtraConstraints, PointEvaluation, evaluate_point, with_deepest
from sipcc_drake.sipcc.exchange import kept_points, separated
from sipcc_drake.sipcc.line_search import line_search
from sipcc_drake.sipcc.mpcc import MpccProgram, prepare_mpcc, solve_mpcc
from sipcc_drake.sipcc.oracle import Oracle, OracleQuery
from sipcc_drake.sipcc.parts import Iterate, LoopContext, StepOutcome, loop_parts
from sipcc_drake.sipcc.problem import SipccProblem
from sipcc_drake.sipcc.result import IterationRecord, SipccMetrics, SipccResult
from sipcc_drake.sipcc.run_record import RunRecord, iteration_record, validate_start
from sipcc_drake.sipcc.settings import SipccSettings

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


def _context(problem: SipccProblem, settings: SipccSettings, clock: PhaseClock) -> LoopContext:
    def evaluate(*args, **kwargs) -> PointEvaluation:
        return clock.problem_call(evaluate_point, *args, **kwargs)

    return LoopContext(problem, ExtraConstraints(problem), settings.termination, evaluate, clock.problem_call)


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
    x, Y, Z, queued = validate_start(problem, x0, initial_index_points, initial_forces)
    term, ex, ls = settings.termination, settings.exchange, settings.line_search
    clock = PhaseClock(term.time_limit_s)
    ctx = _context(problem, settings, clock)
    parts, p, r = loop_parts(settings), problem.index_dim, problem.force_dim
    ev = ctx.evaluate(problem, x, Y, Z, ctx.extra)
    run = RunRecord(problem, term, ctx.assess(ev, math.nan)[0], x, Y, Z)
    mu: float = ls.mu_floor
    mpcc: MpccProgram | None = None
    try:
        for k in range(term.max_outer_iterations):
            # ----- lines 4-7: exchange, then the queued points and the oracle's proposals -----
            clock.check()
            with clock.phase("exchange"):
                keep = kept_points(problem, ev, ex)
                Y_kept, Z_kept = Y[keep], Z[keep]
                queued = separated(problem, Y_kept, queued, ex.min_index_separation)
                s0 = np.asarray(clock.problem_call(problem.aggregate, x, Y_kept, Z_kept)[0], float).ravel() \
                    if problem.num_aggregate else np.zeros(0)
            clock.check()
            with clock.phase("oracle") as oracle_phase:
                query = OracleQuery(x=x, Y=Y_kept, Z=Z_kept, balance_residual=s0,
                                    deepest=(ev.Y_star, ev.g_star))
                proposals = np.asarray(oracle.propose(problem, query), float).reshape(-1, p)
            with clock.phase("exchange"):
                Y_base = np.vstack([Y_kept, queued])
                new = separated(problem, Y_base, proposals, ex.min_index_separation)
                Y_next = np.vstack([Y_base, new])
                Z_next = np.vstack([Z_kept, np.zeros((len(queued) + len(new), r))])
                guards = np.vstack([np.zeros((0, p))] + [
                    g for part in parts if (g := part.guard_points(ctx, x, Y_next)) is not None])
            # ----- lines 8-10: the MPCC at tau_k, from (x_k, Z_k) ------------------------------
            tau, major = settings.complementarity.tau(k), settings.mpcc.major_iterations(k)
            weights = {key: v for part in parts for key, v in part.mpcc_weights(k).items()}
            clock.check()
            with clock.phase("mpcc_build"):
                mpcc = prepare_mpcc(mpcc, problem, x, Y_next, Z_next, tau, settings.mpcc,
                                    major_iterations=major, guards=guards, **weights)
            with clock.phase("mpcc_solve"):
                step = solve_mpcc(mpcc, settings.mpcc, deadline=clock.deadline)
            # ----- lines 11-21, 28: the merit line search along (x_d - x_k, Z_d - Z_k) -----------
            clock.check()
            with clock.phase("line_search") as ls_phase:
                endpoint_balance = math.inf
                if r and problem.num_aggregate:
                    s_d = clock.problem_call(problem.aggregate, step.x_d, Y_next, step.Z_d)[0]
                    endpoint_balance = float(np.linalg.norm(s_d))
                start = ctx.evaluate(problem, x, Y_next, Z_next, ctx.extra, with_gradient=True,
                                     deepest=(ev.Y_star, ev.g_star))
                search = line_search(
                    problem, ctx.extra, ls, start, step.x_d, step.Z_d, mu, evaluate=ctx.evaluate,
                    complete=lambda *a: clock.problem_call(with_deepest, *a),
                    evaluate_g=lambda *a: clock.problem_call(problem.constraint_values, *a),
                )
                mu, step_norm = search.mu, search.alpha * float(np.linalg.norm(step.x_d - x))
                # lines 22-23, the g_min rule: the point is taken either way, so guard whichever is
                queued = search.ev.Y_star[search.ev.g_star <= ls.penetration_limit]
                outcome = StepOutcome(k, Y_next, step, search, endpoint_balance)
                queued = np.vstack([queued] + [
                    q for part in parts if (q := part.after_line_search(ctx, outcome)) is not None])
                # ----- line 29: the success test at the point taken --------------------------------
                ev = search.ev
                for part in parts:
                    ev = part.before_test(ctx, ev)
                metrics, passed = ctx.assess(ev, step_norm)
                accepted = Iterate(ev.x, Y_next, ev.Z, ev, metrics, passed, step_norm)
                for part in parts:
                    accepted = part.on_acceptance(ctx, accepted)
            x, Y, Z, ev, metrics = accepted.x, accepted.Y, accepted.Z, accepted.ev, accepted.metrics
            # ----- bookkeeping, callback, termination ------------------------------------------
            with clock.phase("other"):
                record = iteration_record(
                    outcome, accepted, n_before=len(keep), n_kept=len(Y_kept), n_guards=len(guards),
                    major_iterations=major, tau=tau, oracle_time=oracle_phase.seconds,
                    complementarity_weight=weights.get("complementarity_weight"),
                    line_search_time=ls_phase.seconds, queued=len(queued),
                    approach_weight=weights.get("approach_weight"),
                )
                run.add(record, accepted)
                stop = False
                if callback is not None:
                    state = SipccState(k=k, x=x, Y=Y, Z=Z, metrics=metrics, guards=guards)
                    stop = callback(record, state) is True
            if run.finished(k, accepted.passed, stop, step):
                break
        else:
            run.out_of_iterations()
    except TimeUp:
        run.time_up()
    except KeyboardInterrupt:
        run.interrupted()
    return run.result(clock, ctx.extra)
