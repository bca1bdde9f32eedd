"""The problem's own success conditions and the refinement step (SipccProblem hooks)."""

import math

import numpy as np
import pytest
from problems import DiskInCradleProblem

from sipcc_drake.sipcc import (
    DeepestPointOracle,
    RefinementSettings,
    SipccSettings,
    SipccStatus,
    SuccessCondition,
    TerminationSettings,
    evaluate_success,
    solve_sipcc,
)

SETTINGS = SipccSettings(
    termination=TerminationSettings(complementarity_gap_tolerance=1e-4, max_outer_iterations=15)
)


class _ApexBelow(DiskInCradleProblem):
    """The cradle with one more condition: its apex at least ``margin`` lower than the optimum."""

    def __init__(self, margin: float, **kwargs) -> None:
        super().__init__(**kwargs)
        self.margin = margin
        self.refine_calls = 0

    def success_conditions(self, x, Y, Z):
        limit = self.optimal_apex()[1] - self.margin
        return [SuccessCondition("apex_low_enough", float(x[1]), limit, "m")]


class _RefinedApex(_ApexBelow):
    """The same condition, with a refine that offers the unchanged x (nothing it can fix)."""

    def refine(self, x, Y, Z):
        self.refine_calls += 1
        return np.array(x)


def test_condition_passed_and_ratio():
    """A condition passes at value <= limit; its ratio is value / limit, with 0/0 = 0 and x/0 = inf."""
    assert SuccessCondition("a", 1.0, 2.0).passed and SuccessCondition("a", 2.0, 2.0).passed
    assert not SuccessCondition("a", 2.5, 2.0).passed
    assert SuccessCondition("a", 1.0, 2.0).ratio == pytest.approx(0.5)
    assert SuccessCondition("a", 0.0, 0.0).ratio == 0.0
    assert math.isinf(SuccessCondition("a", 1.0, 0.0).ratio)


def test_balance_residual_is_l1():
    """The success test's balance residual is the L1 norm of s (the paper's code), its 2-norm beside it."""
    problem = DiskInCradleProblem()
    Y = np.array([[*problem.points[200], 0.0]])
    Z = np.zeros((1, 3))
    metrics, _ = evaluate_success(problem, np.array([0.0, -0.2]), Y, Z, SETTINGS.termination)
    s = problem.aggregate(np.array([0.0, -0.2]), Y, Z)[0]
    assert metrics.balance_residual == pytest.approx(np.abs(s).sum(), rel=1e-12)
    assert metrics.balance_residual_l2 == pytest.approx(np.linalg.norm(s), rel=1e-12)


def test_a_failing_condition_keeps_the_run_from_converging():
    """The cradle converges without the extra condition;
    with an unreachable one it never reports converged."""
    start = np.array([0.0, -0.12])
    plain = solve_sipcc(DiskInCradleProblem(), start, DeepestPointOracle(), SETTINGS)
    assert plain.status is SipccStatus.CONVERGED
    problem = _ApexBelow(margin=0.5)  # an apex 50 cm lower: the disk is then not touched
    result = solve_sipcc(problem, start, DeepestPointOracle(), SETTINGS)
    assert result.status is not SipccStatus.CONVERGED
    assert result.metrics.failed_conditions() == ["apex_low_enough"]
    assert result.metrics.scaled_violation(SETTINGS.termination) > 0


def test_a_condition_that_holds_changes_nothing():
    """A condition met at the optimum leaves the run converged at the same apex."""
    problem = _ApexBelow(margin=-0.5)
    result = solve_sipcc(problem, np.array([0.0, -0.12]), DeepestPointOracle(), SETTINGS)
    assert result.status is SipccStatus.CONVERGED
    np.testing.assert_allclose(result.x, problem.optimal_apex(), atol=2e-4)
    assert result.metrics.conditions_passed


def test_refinement_is_asked_only_when_enabled_and_adopted_only_if_it_passes():
    """With refinement on, refine is called when only the problem's condition fails;
    its x (no better) is not adopted."""
    start = np.array([0.0, -0.12])
    off = _RefinedApex(margin=0.5)
    solve_sipcc(off, start, DeepestPointOracle(), SETTINGS)
    assert off.refine_calls == 0
    on = _RefinedApex(margin=0.5)
    settings = SipccSettings(termination=SETTINGS.termination, refinement=RefinementSettings(enabled=True))
    result = solve_sipcc(on, start, DeepestPointOracle(), settings)
    assert on.refine_calls > 0
    assert result.status is not SipccStatus.CONVERGED
