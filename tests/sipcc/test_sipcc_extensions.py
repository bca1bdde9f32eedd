"""Our extensions of Algorithm 1 (elastic MPCC, force support, polishing, line-search options),
checked on the V-cradle whose contacts and forces are known in closed form."""

import math

import numpy as np
from problems import DiskInCradleProblem
from tolerances import VALUE_ATOL

from sipcc_drake.sipcc import (
    ComplementaritySchedule,
    DeepestPointOracle,
    ElasticComplementaritySettings,
    ExchangeSettings,
    ForcePolishSettings,
    ForceSupportSettings,
    FullStepQueueSettings,
    LineSearchSettings,
    MpccSettings,
    SipccSettings,
    TerminationSettings,
    build_mpcc,
    line_search,
    polish_forces,
    solve_mpcc,
    solve_sipcc,
)
from sipcc_drake.sipcc.evaluation import ExtraConstraints, evaluate_point
from sipcc_drake.sipcc.parts import ForceSupport, LoopContext


def _contact_rows(problem):
    """The two closed-form contact points as index rows [p_x, p_y, wall]."""
    p = problem.contact_points()
    return np.array([[*p[0], 0.0], [*p[1], 1.0]])


def test_polish_recovers_the_closed_form_forces():
    """At the optimal apex with zero forces, the polishing QP finds the two contact forces exactly."""
    problem = DiskInCradleProblem()
    x = problem.optimal_apex()
    Y = _contact_rows(problem)
    g, _ = problem.constraint(x, Y)
    polished = polish_forces(problem, Y, g, np.zeros((2, 3)), support_distance=1e-6, gap_weight=0.0)
    assert polished.success
    assert polished.balance_residual < 1e-6
    s0, B = problem.aggregate_linear(Y)
    assert np.linalg.norm(s0 + B @ polished.Z.ravel()) < 1e-6  # recomputed, not the QP's own figure
    assert np.all(problem.conic_matrix(Y)[:, 0, :] @ polished.Z.T >= -1e-9)  # inside the cones
    assert np.allclose(polished.Z[0, 0], polished.Z[1, 0], rtol=1e-3)  # symmetric cradle, equal pushes
    fn, _ = problem.contact_forces()
    assert polished.Z[0, 0] >= fn * (1 - 1e-3)  # never less push than the least-norm closed form


def test_polish_gives_no_force_to_points_apart():
    """A point farther than the support distance gets no force, so one wall alone cannot balance."""
    problem = DiskInCradleProblem()
    x = problem.optimal_apex() + np.array([-0.02, 0.0])  # the cradle moved left: wall 1 leaves the disk
    Y = _contact_rows(problem)
    g, _ = problem.constraint(x, Y)
    assert g[1] > 1e-3
    polished = polish_forces(problem, Y, g, np.zeros((2, 3)), support_distance=1e-3, gap_weight=0.0)
    assert np.all(polished.Z[1] == 0.0)
    assert polished.balance_residual > 0.1


def test_elastic_balance_keeps_an_unbalanceable_mpcc_feasible():
    """With one wall's point only, s = 0 is infeasible; the elastic slack makes SNOPT move on instead."""
    problem = DiskInCradleProblem()
    x = problem.optimal_apex()
    Y = _contact_rows(problem)[:1]
    Z = np.zeros((1, 3))
    hard = solve_mpcc(build_mpcc(problem, x, Y, Z, 1e-3, MpccSettings()), MpccSettings())
    assert hard.status == "infeasible"
    settings = MpccSettings(aggregate_elastic_weight=100.0, major_iterations_initial=50)
    step = solve_mpcc(build_mpcc(problem, x, Y, Z, 1e-3, settings), settings)
    assert step.status != "infeasible"
    s_start = np.linalg.norm(problem.aggregate(x, Y, Z)[0])
    s_end = np.linalg.norm(problem.aggregate(step.x_d, Y, step.Z_d)[0])
    assert s_end < s_start - 1.0  # one wall still carries part of the weight


def test_elastic_complementarity_adds_slacks_whose_pattern_covers_the_jacobian():
    """The elastic complementarity binds N slacks; the evaluator's sparsity pattern covers its Jacobian."""
    problem = DiskInCradleProblem()
    rng = np.random.default_rng(3)
    j = rng.choice(len(problem.points), 4, replace=False)
    Y = np.column_stack([problem.points[j], rng.integers(0, 2, 4)])
    Z = rng.uniform(0.1, 1.0, (4, 3))
    mpcc = build_mpcc(problem, np.array([0.0, -0.12]), Y, Z, 1e-3, MpccSettings(),
                      complementarity_weight=50.0)
    assert "complementarity_slack_cost" in mpcc.bindings
    evaluator = mpcc.contact_evaluator
    assert evaluator.elastic
    v = np.concatenate([[0.0, -0.12], Z[:, 0], rng.uniform(0, 1e-3, 4)])
    values, J = evaluator.values_and_jacobian(v)
    pattern = set(evaluator.sparsity_pattern())
    rows, cols = np.nonzero(J)
    assert all((r, c) in pattern for r, c in zip(rows.tolist(), cols.tolist()))
    # row N + i is g_i z_i - sigma_i
    g, _ = problem.constraint(v[:2], Y)
    assert np.allclose(values[4:], g * Z[:, 0] - v[6:])


def test_force_support_zeroes_forces_at_points_apart():
    """Forces the relaxation left at a point 5 mm away are removed; those in contact stay."""
    problem = DiskInCradleProblem()
    # slide along wall 0 (it stays in contact) so that wall 1 opens by 5 mm
    t = -0.005 / math.sin(2 * problem.psi)
    x = problem.optimal_apex() + t * np.array([math.sin(problem.psi), math.cos(problem.psi)])
    Y = _contact_rows(problem)
    Z = np.array([[1.0, 0.1, 0.0], [1.0, 0.0, 0.1]])
    ev = evaluate_point(problem, x, Y, Z, ExtraConstraints(problem))
    assert ev.g[0] < 1e-3 < ev.g[1]
    ctx = LoopContext(
        problem, ExtraConstraints(problem), TerminationSettings(), evaluate_point, lambda f, *a: f(*a)
    )
    ev_kept = ForceSupport(ForceSupportSettings(distance=1e-3)).before_test(ctx, ev)
    Z_kept = ev_kept.Z
    np.testing.assert_allclose(Z_kept[0], Z[0], rtol=0, atol=VALUE_ATOL)
    assert np.all(Z_kept[1] == 0.0)  # zeroed: exactly 0 on every machine
    assert not np.allclose(ev_kept.s, ev.s)


def test_line_search_can_refuse_a_step_that_only_makes_things_worse():
    """A step deep into the disk never lowers the merit: stay_on_failure keeps x_k, the paper's rule moves."""
    problem = DiskInCradleProblem()
    extra = ExtraConstraints(problem)
    x = problem.optimal_apex()
    Y = _contact_rows(problem)
    Z = np.zeros((2, 3))
    start = evaluate_point(problem, x, Y, Z, extra, with_gradient=True)
    x_d = x + np.array([0.0, 0.04])  # apex pushed up into the disk
    stay = line_search(problem, extra, LineSearchSettings(stay_on_failure=True), start, x_d, Z, 1.0)
    assert not stay.accepted and stay.alpha == 0.0
    np.testing.assert_allclose(stay.x, x, rtol=0, atol=VALUE_ATOL)
    assert stay.full_step is not None and stay.full_step.g_star.min() < -0.01
    move = line_search(problem, extra, LineSearchSettings(), start, x_d, Z, 1.0)
    assert not move.accepted and move.alpha > 0.0 and np.abs(move.x - x).max() > VALUE_ATOL


def test_cradle_converges_to_the_closed_form_with_the_grasp_extensions():
    """With elastic balance and complementarity, force support and polishing on, the cradle still
    finds the closed-form apex and contact forces."""
    problem = DiskInCradleProblem()
    settings = SipccSettings(
        mpcc=MpccSettings(aggregate_elastic_weight=100.0),
        elastic_complementarity=ElasticComplementaritySettings(initial=30.0, balance_gate=0.01, relax=True),
        force_support=ForceSupportSettings(distance=1e-3),
        termination=TerminationSettings(max_outer_iterations=60),
        exchange=ExchangeSettings(distance_threshold=2e-3, force_threshold=1e-3),
        complementarity=ComplementaritySchedule(initial=1e-2, rate=0.5, minimum=1e-7),
        line_search=LineSearchSettings(stay_on_failure=True),
        full_step_queue=FullStepQueueSettings(enabled=True),
        polish=ForcePolishSettings(enabled=True),
    )
    result = solve_sipcc(problem, np.array([0.02, -0.05]), DeepestPointOracle(), settings)
    assert result.converged, result.reason
    assert np.allclose(result.x, problem.optimal_apex(), atol=2e-3)
    loaded = result.forces[:, 0] > 1e-3
    total = result.forces[loaded, 0].sum()
    fn, _ = problem.contact_forces()
    assert abs(total - 2 * fn) < 0.05 * 2 * fn


def test_polished_forces_are_put_exactly_inside_the_cones():
    """_into_cones leaves feasible points alone, keeps normal forces, and ends with A_i z_i >= 0 exactly."""
    from sipcc_drake.sipcc.polish import _into_cones

    rng = np.random.default_rng(7)
    mu, edges = 0.5, 6
    row = -np.ones((1, edges + 1))
    row[0, edges] = mu
    A = np.broadcast_to(row, (40, 1, edges + 1)).copy()
    Z = np.abs(rng.normal(size=(40, edges + 1)))
    Z[:20, :edges] *= 1e-3  # these are inside their cones already
    out = _into_cones(A, Z, edges)
    assert np.all(np.einsum("iar,ir->ia", A, out) >= 0.0)
    np.testing.assert_allclose(out[:, edges], Z[:, edges], rtol=0, atol=VALUE_ATOL)
    inside = np.einsum("iar,ir->ia", A, Z)[:, 0] >= 0
    np.testing.assert_allclose(out[inside], Z[inside], rtol=0, atol=VALUE_ATOL)
    assert np.all(out[~inside, :edges] <= Z[~inside, :edges])
    zero_friction = _into_cones(np.broadcast_to(np.array([[-1.0, -1.0, 0.0]]), (3, 1, 3)).copy(),
                                np.array([[1e-9, 2e-9, 1.0]] * 3), 2)
    np.testing.assert_allclose(zero_friction[:, :2], 0.0, rtol=0, atol=VALUE_ATOL)
