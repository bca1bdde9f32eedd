"""With every departure off, solve_sipcc is the paper's Algorithm 1.

paper_algorithm below is Algorithm 1 written out plainly from the paper (exchange, oracle, MPCC,
backtracking on the merit with mu from eq. (6), the g_min rule, the success test), sharing only
the problem's functions, the MPCC build and solve, and the merit's definition with the library.
On the reference problems the two give the same iterates, to floating-point tolerance.
"""

import numpy as np
import pytest
from problems import ChebyshevProblem, DiskInBowlProblem, DiskInCradleProblem

from sipcc_drake.sipcc import (
    DeepestPointOracle,
    OracleQuery,
    SipccSettings,
    TerminationSettings,
    build_mpcc,
    evaluate_point,
    merit,
    metrics_from_evaluation,
    solve_mpcc,
    solve_sipcc,
    violation_vector,
)
from sipcc_drake.sipcc.evaluation import ExtraConstraints

#: iterates of two code paths (a re-centred MPCC against a fresh build) agree to this.
ITERATE_ATOL = 1e-8


def _add_apart(problem, Y, candidates, separation):
    for y in candidates:
        if len(Y) == 0 or problem.index_distance(y[None], Y).min() >= separation:
            Y = np.vstack([Y, y[None]])
    return Y


def paper_algorithm(problem, x, oracle, settings):
    """Algorithm 1 as the paper writes it (the exchange keeps near OR loaded points, Sec. III.B)."""
    term, ex, ls = settings.termination, settings.exchange, settings.line_search
    p, r, extra = problem.index_dim, problem.force_dim, ExtraConstraints(problem)
    Y, Z, queued, mu_prev = np.zeros((0, p)), np.zeros((0, r)), np.zeros((0, p)), ls.mu_floor
    ev = evaluate_point(problem, x, Y, Z, extra)
    iterates = []
    for k in range(term.max_outer_iterations):
        keep = ev.g <= ex.distance_threshold
        if r:
            keep |= Z[:, problem.normal_force_index] >= ex.force_threshold
        Y, Z = Y[keep], Z[keep]
        s0 = np.asarray(problem.aggregate(x, Y, Z)[0], float) if problem.num_aggregate else np.zeros(0)
        query = OracleQuery(x=x, Y=Y, Z=Z, balance_residual=s0, deepest=(ev.Y_star, ev.g_star))
        n_kept = len(Y)
        Y = _add_apart(problem, Y, queued, ex.min_index_separation)
        Y = _add_apart(problem, Y, np.asarray(oracle.propose(problem, query), float).reshape(-1, p),
                       ex.min_index_separation)
        Z = np.vstack([Z, np.zeros((len(Y) - n_kept, r))])
        mpcc = build_mpcc(problem, x, Y, Z, settings.complementarity.tau(k), settings.mpcc,
                          major_iterations=settings.mpcc.major_iterations(k))
        step = solve_mpcc(mpcc, settings.mpcc)
        start = evaluate_point(problem, x, Y, Z, extra, with_gradient=True)
        dx, dZ = step.x_d - x, step.Z_d - Z
        v = float(np.abs(violation_vector(problem, start, ls.weights)).sum())
        slope = float(start.df_dx @ dx + (start.df_dZ @ dZ.ravel() if dZ.size else 0.0))
        mu = max(ls.mu_floor, 2.0 * slope / v) if v > ls.violation_zero else max(ls.mu_floor, mu_prev)
        phi0 = start.f + mu * v
        alpha = 1.0
        for backtrack in range(ls.max_backtracks + 1):
            trial = evaluate_point(problem, x + alpha * dx, Y, np.maximum(Z + alpha * dZ, 0.0), extra)
            if merit(problem, trial, ls.weights, mu) <= phi0 + 1e-12 * max(1.0, abs(phi0)):
                break
            if backtrack < ls.max_backtracks:
                alpha *= ls.shrink
        mu_prev, ev, x, Z = mu, trial, trial.x, trial.Z  # line 28: the last trial is taken anyway
        queued = ev.Y_star[ev.g_star <= ls.penetration_limit]
        iterates.append(x.copy())
        if metrics_from_evaluation(problem, ev, term, alpha * float(np.linalg.norm(dx)))[1]:
            return iterates, True
    return iterates, False


CASES = {
    "chebyshev": (ChebyshevProblem, lambda pb: np.zeros(pb.num_variables),
                  SipccSettings(termination=TerminationSettings(step_tolerance=1e-7))),
    "cradle": (DiskInCradleProblem, lambda pb: np.array([0.0, -0.12]), SipccSettings()),
    "cradle_penetrating": (DiskInCradleProblem, lambda pb: pb.optimal_apex() + np.array([0.0, 0.02]),
                           SipccSettings()),
    "bowl": (DiskInBowlProblem, lambda pb: pb.centre_at_angle(0.3, 0.005), SipccSettings()),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_every_part_off_is_the_papers_algorithm(name):
    make, start, settings = CASES[name]
    problem = make()
    x0 = start(problem)
    expected, converged = paper_algorithm(problem, x0, DeepestPointOracle(), settings)
    got = []
    result = solve_sipcc(problem, x0, DeepestPointOracle(), settings,
                         callback=lambda record, state: got.append(state.x.copy()))
    assert converged and result.converged, result.reason
    assert len(got) == len(expected)
    np.testing.assert_allclose(np.array(got), np.array(expected), rtol=0, atol=ITERATE_ATOL)
