"""Guard points: rows g >= 0 in the MPCC without force variables, chosen by the problem."""

import numpy as np
import pytest
from problems import ChebyshevProblem
from tolerances import VALUE_ATOL

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc import (
    DeepestPointOracle,
    GuardSettings,
    MpccSettings,
    SipccSettings,
    SipccStatus,
    TerminationSettings,
    build_mpcc,
    solve_mpcc,
)
from sipcc_drake.sipcc.solver import solve_sipcc

GRID = np.linspace(-1.0, 1.0, 21)
GUARDS = np.array([[y, s] for s in (1.0, -1.0) for y in GRID])


class GuardedChebyshev(ChebyshevProblem):
    """The Chebyshev problem whose guards are a fixed 21-point grid per sign (counts its calls)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.guard_calls = 0

    def guard_points(self, x):
        self.guard_calls += 1
        return GUARDS.copy()


class NoGuardsAllowed(ChebyshevProblem):
    def guard_points(self, x):
        raise AssertionError("guard_points called while guards are disabled")


def test_default_problem_has_no_guards():
    """The interface's default guard_points is empty, with the index-point width."""
    problem = ChebyshevProblem()
    assert problem.guard_points(np.zeros(4)).shape == (0, problem.index_dim)


def test_guard_rows_hold_at_the_endpoint_and_change_it():
    """Index points only at y = +-1 let the MPCC's minimax ignore the interior; guards there make the
    endpoint feasible at every guard, which the unguarded endpoint is not."""
    problem = ChebyshevProblem(degree=3)
    Y = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])
    settings = MpccSettings(major_step_limit=None)
    steps = {}
    for name, guards in (("none", None), ("grid", GUARDS)):
        mpcc = build_mpcc(problem, np.zeros(4), Y, np.zeros((4, 0)), 0.0, settings,
                          major_iterations=50, guards=guards)
        assert ("guards" in mpcc.bindings) == (guards is not None)
        steps[name] = solve_mpcc(mpcc, settings)
        assert steps[name].status == "solved"
    g_unguarded = problem.constraint_values(steps["none"].x_d, GUARDS)
    g_guarded = problem.constraint_values(steps["grid"].x_d, GUARDS)
    assert g_unguarded.min() < -1e-2
    assert g_guarded.min() >= -1e-7
    # the guarded minimax over the 21-point grid is at least the continuous optimum 1/4
    assert steps["grid"].x_d[0] >= problem.optimum - 1e-6


def test_guard_binding_is_g_over_x_alone():
    """The guards' binding holds one row g(x, y) per guard, over the n entries of x, bounded by [0, inf)."""
    problem = ChebyshevProblem(degree=3)
    Y = np.array([[1.0, 1.0]])
    mpcc = build_mpcc(problem, np.zeros(4), Y, np.zeros((1, 0)), 0.0, MpccSettings(), guards=GUARDS)
    binding = mpcc.bindings["guards"]
    assert binding.variables().size == problem.num_variables
    x = np.array([0.3, 0.1, -0.2, 0.4])
    np.testing.assert_allclose(binding.evaluator().Eval(x), problem.constraint_values(x, GUARDS), atol=1e-12)
    lower = binding.evaluator().lower_bound()
    np.testing.assert_allclose(lower, np.zeros(len(GUARDS)), rtol=0, atol=VALUE_ATOL)
    assert np.all(np.isinf(binding.evaluator().upper_bound()))
    np.testing.assert_allclose(mpcc.guards, GUARDS, rtol=0, atol=VALUE_ATOL)


def test_solver_dedups_guards_against_the_index_set_and_records_their_count():
    """Every outer iteration the MPCC gets the problem's guards minus those within the separation
    of an index point of the same group; the record counts them; the run still converges."""
    problem = GuardedChebyshev(degree=3)
    separation = 0.08  # below the grid step 0.1: the guards never drop one another
    settings = SipccSettings(
        termination=TerminationSettings(step_tolerance=1e-7),
        guards=GuardSettings(enabled=True, separation=separation),
    )
    expected = []

    def callback(record, state):
        d = problem.index_distance(GUARDS, state.Y)
        expected.append(int(np.sum(d.min(axis=1) >= separation)) if len(state.Y) else len(GUARDS))
        assert record.n_guards == expected[-1]

    result = solve_sipcc(problem, np.zeros(4), DeepestPointOracle(), settings, callback=callback)
    assert result.status is SipccStatus.CONVERGED, result.reason
    assert result.x[0] == pytest.approx(problem.optimum, abs=1e-4)
    assert problem.guard_calls == len(result.history) > 0
    assert 0 < min(expected) and max(expected) < len(GUARDS)  # some dropped, some kept


def test_disabled_guards_are_never_asked_for():
    """With the default settings solve_sipcc does not call guard_points and records no guards."""
    problem = NoGuardsAllowed(degree=3)
    result = solve_sipcc(problem, np.zeros(4), DeepestPointOracle(),
                         SipccSettings(termination=TerminationSettings(step_tolerance=1e-7)))
    assert result.status is SipccStatus.CONVERGED
    assert all(h.n_guards == 0 for h in result.history)


def test_negative_separation_is_refused():
    """GuardSettings names the field and what it accepts."""
    with pytest.raises(InputError, match="GuardSettings.separation"):
        GuardSettings(enabled=True, separation=-1.0)
