"""The instantiated MPCC: structure, evaluator Jacobians and their sparsity, solve endpoints."""

import time

import numpy as np
import pytest
from problems import ChebyshevProblem, DiskInBowlProblem, DiskInCradleProblem
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import LinearConstraint, LinearEqualityConstraint
from tolerances import VALUE_ATOL

from sipcc_drake.sipcc import MpccSettings, build_mpcc, rewarm_mpcc, solve_mpcc
from sipcc_drake.sipcc.clock import TimeUp


def _bowl_setup(N=6, seed=0):
    rng = np.random.default_rng(seed)
    problem = DiskInBowlProblem()
    Y = problem.offsets[rng.choice(len(problem.offsets), N, replace=False)]
    x = problem.centre_at_angle(0.3, 0.002)
    Z = rng.uniform(0.1, 2.0, size=(N, 3))
    return problem, x, Y, Z


def _cradle_setup(N=5, seed=1):
    rng = np.random.default_rng(seed)
    problem = DiskInCradleProblem()
    j = rng.choice(len(problem.points), N, replace=False)
    Y = np.column_stack([problem.points[j], rng.integers(0, 2, N)])
    return problem, np.array([0.01, -0.11]), Y, rng.uniform(0.1, 2.0, size=(N, 3))


def _finite_difference(f, v, h=1e-7):
    f0 = f(v)
    J = np.zeros((len(f0), len(v)))
    for j in range(len(v)):
        e = np.zeros(len(v))
        e[j] = h
        J[:, j] = (f(v + e) - f(v - e)) / (2 * h)
    return J


def _binding_values(mpcc, name):
    binding = mpcc.bindings[name]
    return binding, mpcc.prog.FindDecisionVariableIndices(binding.variables())


def _chebyshev_setup():
    problem = ChebyshevProblem()
    Y = np.array([[0.0, 1.0], [0.5, -1.0], [-0.7, 1.0]])
    return problem, np.array([0.1, 0.2, 0.3, 0.4]), Y, np.zeros((3, 0))


def _missing_from_pattern(mpcc, problem, x, Z):
    binding = mpcc.bindings["contact"]
    pattern = set(binding.evaluator().gradient_sparsity_pattern())
    v = np.concatenate([x, Z[:, problem.normal_force_index]]) if problem.force_dim else x
    J = _finite_difference(lambda w: np.asarray(binding.evaluator().Eval(w), float), v)
    rows, cols = np.nonzero(np.abs(J) > 1e-9)
    return [(r, c) for r, c in zip(rows, cols) if (r, c) not in pattern], len(pattern), J.size


@pytest.mark.parametrize("setup", [_bowl_setup, _cradle_setup, _chebyshev_setup])
def test_contact_sparsity_pattern_covers_the_jacobian(setup):
    """Every nonzero of the contact evaluator's Jacobian (finite differences) is in its declared pattern."""
    problem, x, Y, Z = setup()
    mpcc = build_mpcc(problem, x, Y, Z, 1e-3, MpccSettings())
    missing, n_pattern, n_full = _missing_from_pattern(mpcc, problem, x, Z)
    assert not missing, f"Jacobian entries outside the sparsity pattern: {missing[:5]}"
    assert n_pattern < n_full  # the pattern says something (z_j not in row N+i for j != i; c_j at y = 0)


def test_sparsity_check_catches_an_undeclared_dependence():
    """A problem declaring too sparse a pattern is caught by the coverage check (SNOPT would drop entries)."""

    class Wrong(ChebyshevProblem):
        def constraint_sparsity(self, Y):
            S = super().constraint_sparsity(Y)
            S[:, 1] = False  # g does depend on c_0
            return S

    problem, x, Y, Z = _chebyshev_setup()
    problem = Wrong()
    mpcc = build_mpcc(problem, x, Y, Z, 1e-3, MpccSettings())
    missing, _, _ = _missing_from_pattern(mpcc, problem, x, Z)
    assert {c for _, c in missing} == {1}


@pytest.mark.parametrize("setup", [_bowl_setup, _cradle_setup])
def test_autodiff_jacobians_match_finite_differences(setup):
    """The AutoDiff paths (fast identity seed and general seed) of each evaluator give the true Jacobian."""
    problem, x, Y, Z = setup()
    mpcc = build_mpcc(problem, x, Y, Z, 1e-3, MpccSettings())
    names = ["contact"] + (["aggregate"] if not problem.aggregate_is_linear else [])
    for name in names:
        binding = mpcc.bindings[name]
        idx = mpcc.prog.FindDecisionVariableIndices(binding.variables())
        v = np.concatenate([x, Z.ravel()])[idx] if name == "aggregate" else np.concatenate([x, Z[:, 0]])
        evaluator = binding.evaluator()
        J_fd = _finite_difference(lambda w: np.asarray(evaluator.Eval(w), float), v)
        out = evaluator.Eval(InitializeAutoDiff(v))
        np.testing.assert_allclose(ExtractGradient(out), J_fd, atol=1e-6, err_msg=name)
        seed = 2.0 * np.eye(len(v))
        out2 = evaluator.Eval(InitializeAutoDiff(v, seed))
        np.testing.assert_allclose(ExtractGradient(out2), 2.0 * J_fd, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(ExtractValue(out2).ravel(), evaluator.Eval(v), atol=1e-12)


def test_objective_gradient_matches_finite_differences():
    """The objective cost's AutoDiff gradient is the problem's gradient."""
    problem, x, Y, Z = _bowl_setup()
    mpcc = build_mpcc(problem, x, Y, Z, 1e-3, MpccSettings())
    cost = mpcc.bindings["objective"].evaluator()
    v = np.concatenate([x, Z.ravel()])
    g_fd = _finite_difference(lambda w: np.atleast_1d(cost.Eval(w)).astype(float), v)[0]
    grad = ExtractGradient(cost.Eval(InitializeAutoDiff(v)))
    np.testing.assert_allclose(grad.ravel(), g_fd, atol=1e-6)


def test_structure_of_the_built_program():
    """Variables n + N r; one sparse conic constraint of N rows; linear aggregate only when declared."""
    problem, x, Y, Z = _cradle_setup(N=5)
    mpcc = build_mpcc(problem, x, Y, Z, 1e-2, MpccSettings())
    assert mpcc.prog.num_vars() == 2 + 5 * 3
    assert mpcc.Z_vars.shape == (5, 3) and mpcc.x_vars.shape == (2,)
    conic = mpcc.bindings["conic"].evaluator()
    assert isinstance(conic, LinearConstraint) and conic.num_constraints() == 5
    assert isinstance(mpcc.bindings["aggregate"].evaluator(), LinearEqualityConstraint)
    contact = mpcc.bindings["contact"].evaluator()
    assert contact.num_constraints() == 10
    np.testing.assert_allclose(contact.upper_bound()[5:], 1e-2, rtol=0, atol=VALUE_ATOL)
    np.testing.assert_allclose(mpcc.prog.GetInitialGuess(mpcc.x_vars), x, rtol=0, atol=VALUE_ATOL)

    bowl, xb, Yb, Zb = _bowl_setup()
    mpcc_b = build_mpcc(bowl, xb, Yb, Zb, 1e-2, MpccSettings())
    assert not isinstance(mpcc_b.bindings["aggregate"].evaluator(), LinearEqualityConstraint)


def test_trust_region_box_intersects_the_bounds():
    """With a trust region the x bounds are the box around x_k intersected with the problem's bounds."""
    problem, x, Y, Z = _bowl_setup()
    mpcc = build_mpcc(problem, x, Y, Z, 1e-2, MpccSettings(trust_region=0.01))
    box = mpcc.bindings["x_bounds"].evaluator()
    np.testing.assert_allclose(box.lower_bound(), np.maximum(x - 0.01, -0.2))
    np.testing.assert_allclose(box.upper_bound(), np.minimum(x + 0.01, 0.2))


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_rewarmed_program_solves_like_a_fresh_build(solver):
    """Re-centred on a new iterate, tau, weight and limit,
    a program has the fresh build's bounds and endpoint."""
    problem, x1, Y, Z1 = _bowl_setup()
    x2, Z2 = problem.centre_at_angle(0.25, 0.004), 0.5 * Z1[::-1]
    settings = MpccSettings(solver=solver, trust_region=0.01)
    mpcc = build_mpcc(problem, x1, Y, Z1, 1e-2, settings, major_iterations=3, complementarity_weight=10.0)
    solve_mpcc(mpcc, settings)
    assert rewarm_mpcc(mpcc, x2, Z2, 1e-3, settings, major_iterations=5, complementarity_weight=100.0)
    fresh = build_mpcc(problem, x2, Y, Z2, 1e-3, settings, major_iterations=5, complementarity_weight=100.0)
    for name in ("x_bounds", "contact", "complementarity_slack_cost"):
        a, b = mpcc.bindings[name].evaluator(), fresh.bindings[name].evaluator()
        if name.endswith("cost"):
            np.testing.assert_allclose(a.a(), b.a(), rtol=0, atol=VALUE_ATOL)
        else:
            np.testing.assert_allclose(a.lower_bound(), b.lower_bound(), rtol=0, atol=VALUE_ATOL)
            np.testing.assert_allclose(a.upper_bound(), b.upper_bound(), rtol=0, atol=VALUE_ATOL)
    guess = mpcc.prog.GetInitialGuess(mpcc.Z_vars.ravel())
    np.testing.assert_allclose(guess, Z2.ravel(), rtol=0, atol=VALUE_ATOL)
    step, step_fresh = solve_mpcc(mpcc, settings), solve_mpcc(fresh, settings)
    assert step.status == step_fresh.status
    np.testing.assert_allclose(step.x_d, step_fresh.x_d, rtol=0, atol=1e-12)
    np.testing.assert_allclose(step.Z_d, step_fresh.Z_d, rtol=0, atol=1e-12)


def test_rewarm_refuses_a_change_of_structure():
    """Switching the elastic complementarity on or off needs a new program:
    rewarm says no and changes nothing."""
    problem, x, Y, Z = _bowl_setup()
    settings = MpccSettings()
    plain = build_mpcc(problem, x, Y, Z, 1e-2, settings)
    assert not rewarm_mpcc(plain, x + 0.001, Z, 1e-3, settings, complementarity_weight=10.0)
    np.testing.assert_allclose(plain.prog.GetInitialGuess(plain.x_vars), x, rtol=0, atol=VALUE_ATOL)
    elastic = build_mpcc(problem, x, Y, Z, 1e-2, settings, complementarity_weight=10.0)
    assert not rewarm_mpcc(elastic, x, Z, 1e-3, settings)


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_iteration_limit_still_returns_an_endpoint(solver):
    """A solve stopped by its iteration limit reports it and still returns finite (x_d, Z_d)."""
    problem, x, Y, Z = _bowl_setup()
    settings = MpccSettings(solver=solver)
    mpcc = build_mpcc(problem, x, Y, Z, 1e-3, settings, major_iterations=1)
    step = solve_mpcc(mpcc, settings)
    assert step.status == "iteration_limit" and not step.success
    assert np.all(np.isfinite(step.x_d)) and step.Z_d.shape == Z.shape
    assert step.evaluator_calls > 0


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_a_solve_past_its_deadline_stops_at_its_next_evaluator_call(solver):
    """SNOPT's own time limit does not stop a CPU-bound solve: the evaluators do. Past the deadline
    the solve raises TimeUp after one evaluator call; the program then solves as before."""
    problem, x, Y, Z = _bowl_setup()
    settings = MpccSettings(solver=solver)
    mpcc = build_mpcc(problem, x, Y, Z, 1e-3, settings, major_iterations=5)
    expected = solve_mpcc(build_mpcc(problem, x, Y, Z, 1e-3, settings, major_iterations=5), settings)
    calls = mpcc.counter.total
    with pytest.raises(TimeUp):
        solve_mpcc(mpcc, settings, deadline=time.perf_counter())
    assert mpcc.counter.total == calls + 1
    step = solve_mpcc(mpcc, settings)
    assert step.status == expected.status
    np.testing.assert_allclose(step.x_d, expected.x_d, rtol=0, atol=1e-12)


def test_pure_sip_without_forces_builds_and_solves():
    """With r = 0 the MPCC has only x and N rows g >= 0; SNOPT solves the discretised Chebyshev LP."""
    problem = ChebyshevProblem()
    y = np.cos(np.pi * np.arange(4) / 3)  # Chebyshev extrema of T_3
    Y = np.array([[v, s] for v in y for s in (1.0, -1.0)])
    settings = MpccSettings(major_step_limit=None)
    mpcc = build_mpcc(problem, np.zeros(4), Y, np.zeros((len(Y), 0)), 0.0, settings, major_iterations=50)
    assert mpcc.prog.num_vars() == 4
    step = solve_mpcc(mpcc, settings)
    assert step.status == "solved"
    assert step.x_d[0] == pytest.approx(0.25, abs=1e-6)
