"""The merit line search of Algorithm 1 (lines 11-21, 28; paper Sec. III.D, eq. (5)-(6)).

phi = f + mu_k ||v||_1 is backtracked from (x_k, Z_k) along the MPCC's step (x_d - x_k, Z_d - Z_k);
mu_k comes from eq. (6), doubled. A trial is first bounded from below without the whole-domain
query (the deepest points known so far), so one already worse is rejected cheaply; the bound
never rejects a trial the exact merit would accept.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sipcc_drake.sipcc.evaluation import (
    NO_DEEPEST,
    ExtraConstraints,
    PointEvaluation,
    evaluate_point,
    merit,
    violation_vector,
    with_deepest,
)
from sipcc_drake.sipcc.problem import SipccProblem
from sipcc_drake.sipcc.settings import LineSearchSettings


@dataclass
class LineSearchOutcome:
    """Where the backtracking ended: the iterate taken (x, Z, its evaluation ev), its merit and
    mu_k, the step length alpha and whether the merit decreased (accepted)."""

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


def line_search(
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
) -> LineSearchOutcome:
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
                    return LineSearchOutcome(x, Z, start, phi0, mu, 0.0, False, backtracks, full_step)
            ev = complete(problem, cheap)
        phi = merit(problem, ev, ls.weights, mu)
        if phi <= phi0 + tolerance:
            return LineSearchOutcome(x_t, Z_t, ev, phi, mu, alpha, True, backtracks, full_step)
        probes = np.vstack([probes, ev.Y_star[ev.g_star < 0.0]])  # where this trial penetrated
        if backtracks >= ls.max_backtracks:
            if ls.stay_on_failure:  # no trial decreased the merit: keep the iterate
                return LineSearchOutcome(x, Z, start, phi0, mu, 0.0, False, backtracks, full_step)
            # Algorithm 1 line 28: the last trial is taken anyway
            return LineSearchOutcome(x_t, Z_t, ev, phi, mu, alpha, False, backtracks, full_step)
        alpha *= ls.shrink
        backtracks += 1
