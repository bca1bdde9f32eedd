"""The load-gated rows hook (SipccProblem.gated_rows): load_i * h_k(x) <= tau in the MPCC, counted by
the merit, respected by the force polish; checked on the V-cradle with a gate on its right wall."""

import numpy as np
from problems import DiskInCradleProblem

from sipcc_drake.sipcc import MeritWeights, MpccSettings, build_mpcc, polish_forces
from sipcc_drake.sipcc.evaluation import evaluate_point, merit
from sipcc_drake.sipcc.mpcc.evaluators import EvaluatorCounter, GatedRowsEvaluator
from sipcc_drake.sipcc.mpcc.program import prepare_mpcc


class GatedCradle(DiskInCradleProblem):
    """The cradle whose wall-0 index points may carry force only while the apex is left of `limit`
    (h = a_x - limit) and low enough (h = a_y + 0.2 * a_x^2 - lift): two rows per wall-0 point."""

    def __init__(self, limit: float, lift: float = 0.0) -> None:
        super().__init__()
        self.limit, self.lift = limit, lift

    def gated_row_points(self, Y):
        wall0 = np.flatnonzero(Y[:, 2] == 0)
        return np.concatenate([wall0, wall0])

    def gated_rows(self, x, Y):
        K = len(self.gated_row_points(Y)) // 2
        h = np.concatenate([np.full(K, x[0] - self.limit), np.full(K, x[1] + 0.2 * x[0] ** 2 - self.lift)])
        J = np.zeros((2 * K, 2))
        J[:K, 0] = 1.0
        J[K:, 0], J[K:, 1] = 0.4 * x[0], 1.0
        return h, J


def _rows(problem):
    p = problem.contact_points()
    return np.array([[*p[0], 0.0], [*p[1], 1.0]])


def test_the_mpcc_gets_one_gated_row_per_gated_point_bounded_by_tau():
    """The MPCC has a "gated" binding of K rows with upper bound tau; a problem without gates has none."""
    problem = GatedCradle(limit=-0.01)
    Y = _rows(problem)
    x = problem.optimal_apex()
    mpcc = build_mpcc(problem, x, Y, np.zeros((2, 3)), 1e-4, MpccSettings())
    evaluator = mpcc.bindings["gated"].evaluator()
    assert evaluator.num_constraints() == 2
    np.testing.assert_allclose(evaluator.upper_bound(), 1e-4, rtol=0)
    load = 2.0
    values = evaluator.Eval(np.concatenate([x, [load, load]]))
    np.testing.assert_allclose(values, load * np.array([x[0] + 0.01, x[1] + 0.2 * x[0] ** 2]), atol=1e-12)
    plain = build_mpcc(DiskInCradleProblem(), x, Y, np.zeros((2, 3)), 1e-4, MpccSettings())
    assert "gated" not in plain.bindings


def test_gated_rows_jacobian_matches_finite_differences():
    """d(load * h)/d[x, load] of the evaluator agrees with central differences (1e-7 steps)."""
    problem = GatedCradle(limit=-0.01)
    Y = _rows(problem)
    evaluator = GatedRowsEvaluator(problem, Y, problem.gated_row_points(Y), EvaluatorCounter())
    v = np.array([0.013, -0.09, 1.5, 0.7])
    _, J = evaluator.values_and_jacobian(v)
    numeric = np.zeros_like(J)
    for i in range(v.size):
        dv = np.zeros(v.size)
        dv[i] = 1e-7
        plus, minus = evaluator.values_and_jacobian(v + dv)[0], evaluator.values_and_jacobian(v - dv)[0]
        numeric[:, i] = (plus - minus) / 2e-7
    np.testing.assert_allclose(J, numeric, atol=1e-7)


def test_merit_counts_a_violated_gated_row_with_the_complementarity_weight():
    """A 2 N load on a wall-0 point whose gate is 0.01 past its limit raises the merit by
    mu * complementarity weight * 2 N * 0.01 over the same point ungated."""
    Y = _rows(DiskInCradleProblem())
    x = DiskInCradleProblem().optimal_apex()
    Z = np.zeros((2, 3))
    Z[0, 0] = 2.0
    gated = GatedCradle(limit=x[0] - 0.01, lift=1.0)  # the second row is far from binding
    weights, mu = MeritWeights(), 3.0
    ev_gated = evaluate_point(gated, x, Y, Z, None)
    ev_plain = evaluate_point(DiskInCradleProblem(), x, Y, Z, None)
    np.testing.assert_allclose(ev_gated.gated, [2.0 * 0.01, 2.0 * (x[1] + 0.2 * x[0] ** 2 - 1.0)], atol=1e-12)
    increase = merit(gated, ev_gated, weights, mu) - merit(DiskInCradleProblem(), ev_plain, weights, mu)
    np.testing.assert_allclose(increase, mu * weights.complementarity * 2.0 * 0.01, rtol=1e-9)


def test_polish_gives_no_force_where_a_gated_row_is_violated():
    """At the optimal apex both walls touch; with wall 0 gated off (h > 0 there) the polish loads only
    wall 1, which cannot balance alone; without x the gate is not seen and both walls balance."""
    problem = GatedCradle(limit=-0.01)
    x = problem.optimal_apex()
    Y = _rows(problem)
    g, _ = problem.constraint(x, Y)
    blind = polish_forces(problem, Y, g, np.zeros((2, 3)), support_distance=1e-6, gap_weight=0.0)
    assert blind.balance_residual < 1e-6
    gated = polish_forces(problem, Y, g, np.zeros((2, 3)), support_distance=1e-6, gap_weight=0.0, x=x)
    assert np.all(gated.Z[0] == 0.0)
    assert gated.balance_residual > 0.1


def test_a_program_is_rebuilt_when_the_problem_gates_new_rows():
    """prepare_mpcc re-centres the previous program over the same index set, but builds a new one
    once the problem gives that set load-gated rows it did not have (a gate switched on mid-solve)."""
    problem = GatedCradle(limit=-0.01)
    problem.on = False
    problem.gated_row_points = lambda Y: (np.flatnonzero(Y[:, 2] == 0).repeat(2) if problem.on
                                          else np.zeros(0, dtype=np.int64))
    Y = _rows(problem)
    x, Z = problem.optimal_apex(), np.zeros((2, 3))
    first = build_mpcc(problem, x, Y, Z, 1e-4, MpccSettings())
    assert "gated" not in first.bindings
    assert prepare_mpcc(first, problem, x, Y, Z, 1e-4, MpccSettings()) is first
    problem.on = True
    rebuilt = prepare_mpcc(first, problem, x, Y, Z, 1e-4, MpccSettings())
    assert rebuilt is not first and "gated" in rebuilt.bindings
