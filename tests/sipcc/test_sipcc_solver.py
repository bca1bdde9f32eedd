"""solve_sipcc (Algorithm 1) on reference problems with known solutions."""

import dataclasses

import numpy as np
import pytest
from problems import GRAVITY, ChebyshevProblem, DiskInBowlProblem, DiskInCradleProblem

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc import (
    DeepestPointOracle,
    ExchangeSettings,
    MpccSettings,
    SipccSettings,
    SipccStatus,
    TerminationSettings,
    evaluate_success,
    solve_sipcc,
)

CHEBYSHEV = SipccSettings(termination=TerminationSettings(step_tolerance=1e-7))


def _assert_success_metrics(problem, result):
    """The returned metrics pass the paper's test and agree with a fresh evaluation."""
    term = SipccSettings().termination
    metrics, passed = evaluate_success(problem, result.x, result.index_points, result.forces, term)
    assert passed
    assert metrics.penetration < term.penetration_tolerance
    assert metrics.complementarity_gap < term.complementarity_gap_tolerance
    assert metrics.balance_residual < term.balance_tolerance
    assert metrics.balance_residual == pytest.approx(result.metrics.balance_residual, abs=1e-12)


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_chebyshev_best_uniform_approximation(solver):
    """x^3 on [-1, 1] by a quadratic: error 2^(1-3) = 0.25 with p*(y) = 0.75 y, with SNOPT and Ipopt."""
    problem = ChebyshevProblem(degree=3)
    settings = dataclasses.replace(CHEBYSHEV, mpcc=MpccSettings(solver=solver))
    result = solve_sipcc(problem, np.zeros(4), DeepestPointOracle(), settings)
    assert result.status is SipccStatus.CONVERGED, result.reason
    assert result.x[0] == pytest.approx(problem.optimum, abs=1e-4)
    np.testing.assert_allclose(result.x[1:], problem.optimal_coefficients(), atol=1e-3)
    assert result.metrics.penetration < 1e-3
    assert all(h.mpcc_status in ("solved", "iteration_limit") for h in result.history)


def test_chebyshev_degree_four():
    """x^4 on [-1, 1] by a cubic: best uniform error 2^(1-4) = 0.125."""
    problem = ChebyshevProblem(degree=4)
    result = solve_sipcc(problem, np.zeros(5), DeepestPointOracle(), CHEBYSHEV)
    assert result.status is SipccStatus.CONVERGED, result.reason
    assert result.x[0] == pytest.approx(0.125, abs=1e-4)


def test_extra_constraints_enter_the_mpcc_and_the_metrics():
    """With the extra constraint c_1 = 0.5 the best error for x^3 is max |y^3 - 0.5 y| = 0.5 (at y = 1),
    the even coefficients stay 0, and the extra violation at the result is ~0."""
    problem = ChebyshevProblem(degree=3, fixed=(1, 0.5))
    result = solve_sipcc(problem, np.zeros(4), DeepestPointOracle(), CHEBYSHEV)
    assert result.status is SipccStatus.CONVERGED, result.reason
    assert result.x[0] == pytest.approx(0.5, abs=1e-4)
    np.testing.assert_allclose(result.x[1:], [0.0, 0.5, 0.0], atol=1e-4)
    assert result.metrics.extra_violation < 1e-8
    off, _ = evaluate_success(problem, np.array([0.5, 0.0, 0.4, 0.0]), result.index_points, result.forces,
                              CHEBYSHEV.termination)
    assert off.extra_violation == pytest.approx(0.1)


@pytest.mark.parametrize("stop_after", [None, 5])
def test_infeasible_problem_ends_with_a_status_not_an_exception(stop_after):
    """With t <= 0.1 < 0.25 the SIP is infeasible: the run stops (on the iteration cap, or failed after
    consecutive infeasible MPCCs), not converged, and its reason says infeasible."""
    problem = ChebyshevProblem(degree=3, t_max=0.1)
    termination = dataclasses.replace(
        CHEBYSHEV.termination, max_outer_iterations=30, max_consecutive_infeasible=stop_after
    )
    settings = dataclasses.replace(CHEBYSHEV, termination=termination)
    result = solve_sipcc(problem, np.zeros(4), DeepestPointOracle(), settings)
    expected = SipccStatus.MAX_ITERATIONS if stop_after is None else SipccStatus.FAILED
    assert result.status is expected, result.reason
    assert "infeasible" in result.reason
    assert result.iterations <= 30
    assert result.metrics.penetration > 0.1  # max |x^3 - p| >= 0.25 > t


def test_time_limit_is_honoured():
    """A tiny wall-clock budget ends the run with status time_limit before the iteration cap."""
    problem = DiskInBowlProblem()
    settings = SipccSettings(termination=TerminationSettings(time_limit_s=1e-3, max_outer_iterations=1000))
    result = solve_sipcc(problem, problem.centre_at_angle(1.0, 0.005), DeepestPointOracle(), settings)
    assert result.status is SipccStatus.TIME_LIMIT
    assert "time limit" in result.reason
    assert result.iterations < 1000


def test_disk_in_cradle_closed_form():
    """A disk in a V cradle (half-angle 30 deg, mu 0.5): apex at rho/sin(psi) below the centre,
    two contacts at the tangent points, each with f_N = (m g / 2) / (sin psi + mu cos psi) and
    friction at the cone limit."""
    problem = DiskInCradleProblem()
    settings = SipccSettings(termination=TerminationSettings(complementarity_gap_tolerance=1e-4))
    result = solve_sipcc(problem, np.array([0.0, -0.12]), DeepestPointOracle(), settings)
    assert result.status is SipccStatus.CONVERGED, result.reason
    np.testing.assert_allclose(result.x, problem.optimal_apex(), atol=2e-4)
    _assert_success_metrics(problem, result)
    fn, ft = problem.contact_forces()
    loaded = result.forces[:, 0] > 1e-2
    Y, Z = result.index_points[loaded], result.forces[loaded]
    for wall in (0, 1):
        on_wall = Y[:, 2] == wall
        assert on_wall.any(), f"no loaded contact on wall {wall}"
        distance = np.linalg.norm(Y[on_wall, :2] - problem.contact_points()[wall], axis=1)
        assert distance.max() < 2e-3  # within two samples of the tangent point
        assert Z[on_wall, 0].sum() == pytest.approx(fn, rel=1e-2)
        assert np.abs(Z[on_wall, 1] - Z[on_wall, 2]).sum() == pytest.approx(ft, rel=1e-2)


def test_disk_in_cradle_started_penetrating_is_pushed_out():
    """The cradle started 2 cm too high (disk 1 cm deep in both walls) ends with penetration < eps_p."""
    problem = DiskInCradleProblem()
    x0 = problem.optimal_apex() + np.array([0.0, 0.02])
    result = solve_sipcc(problem, x0, DeepestPointOracle())
    assert min(problem.deepest_points(x0)[1]) < -5e-3
    assert result.status is SipccStatus.CONVERGED, result.reason
    assert result.metrics.penetration < 1e-3
    np.testing.assert_allclose(result.x, problem.optimal_apex(), atol=1e-3)


def test_disk_in_bowl_rests_at_the_bottom():
    """A disk in a bowl (nonlinear aggregate): centre at (0, -(R - rho)), loaded points at the bottom,
    total contact force (0, m g)."""
    problem = DiskInBowlProblem()
    result = solve_sipcc(problem, problem.centre_at_angle(0.3, 0.005), DeepestPointOracle())
    assert result.status is SipccStatus.CONVERGED, result.reason
    np.testing.assert_allclose(result.x, problem.optimal_centre(), atol=2e-3)
    _assert_success_metrics(problem, result)
    loaded = result.forces[:, 0] > 1e-2
    assert np.all(np.abs(result.index_points[loaded, 0]) < 5e-3)
    assert np.all(result.index_points[loaded, 1] < -0.049)
    assert result.forces[loaded, 0].sum() == pytest.approx(problem.mass * GRAVITY, rel=2e-2)


def test_disk_in_bowl_started_penetrating_is_pushed_out():
    """The disk started 1 cm into the bowl ends with penetration below eps_p."""
    problem = DiskInBowlProblem()
    x0 = problem.optimal_centre() + np.array([0.002, -0.01])
    assert problem.deepest_points(x0)[1][0] < -9e-3
    result = solve_sipcc(problem, x0, DeepestPointOracle())
    assert result.status is SipccStatus.CONVERGED, result.reason
    assert result.metrics.penetration < 1e-3
    np.testing.assert_allclose(result.x, problem.optimal_centre(), atol=2e-3)


def test_contact_region_moves_points_are_added_then_dropped():
    """Started high on the bowl's side, the disk slides to the bottom: the oracle adds points along the
    way and the exchange drops the early ones once far and unloaded."""
    problem = DiskInBowlProblem()
    settings = SipccSettings(exchange=ExchangeSettings(force_threshold=0.05, distance_threshold=2e-3))
    x0 = problem.centre_at_angle(1.0, 0.005)
    first = problem.deepest_points(x0)[0][0]
    result = solve_sipcc(problem, x0, DeepestPointOracle(), settings)
    assert result.status is SipccStatus.CONVERGED, result.reason
    assert sum(h.n_added for h in result.history) >= 3
    assert sum(h.n_dropped for h in result.history) >= 1
    assert not np.any(np.all(np.isclose(result.index_points, first), axis=1)), "first point not dropped"
    np.testing.assert_allclose(result.x, problem.optimal_centre(), atol=2e-3)


def test_callback_can_stop_the_run():
    """A callback returning True stops the run after that iteration with status stopped."""
    problem = DiskInBowlProblem()
    seen = []

    def callback(record, state):
        seen.append((record.k, state.x.copy()))
        return record.k == 1

    x0 = problem.centre_at_angle(1.0, 0.005)
    result = solve_sipcc(problem, x0, DeepestPointOracle(), callback=callback)
    assert result.status is SipccStatus.STOPPED
    assert [k for k, _ in seen] == [0, 1] and result.iterations == 2


def test_keyboard_interrupt_returns_the_best_iterate():
    """Ctrl-C inside the loop gives status interrupted and a result, not a traceback."""
    problem = DiskInBowlProblem()

    def callback(record, state):
        if record.k == 2:
            raise KeyboardInterrupt

    x0 = problem.centre_at_angle(1.0, 0.005)
    result = solve_sipcc(problem, x0, DeepestPointOracle(), callback=callback)
    assert result.status is SipccStatus.INTERRUPTED
    assert result.iterations == 3 and np.all(np.isfinite(result.x))


def test_keyboard_interrupt_inside_the_mpcc_solve_is_caught():
    """Ctrl-C raised inside a problem function while SNOPT runs also ends with status interrupted."""

    class Interrupting(DiskInBowlProblem):
        calls = 0

        def constraint(self, x, Y):
            Interrupting.calls += 1
            if Interrupting.calls == 40:
                raise KeyboardInterrupt
            return super().constraint(x, Y)

    problem = Interrupting()
    result = solve_sipcc(problem, problem.centre_at_angle(1.0, 0.005), DeepestPointOracle())
    assert result.status is SipccStatus.INTERRUPTED
    assert np.all(np.isfinite(result.x))


def test_not_converged_returns_the_best_iterate_with_fresh_metrics():
    """Stopped by the iteration cap, the result is the least-violating iterate and its metrics are fresh."""
    problem = DiskInBowlProblem()
    settings = SipccSettings(termination=TerminationSettings(max_outer_iterations=3))
    result = solve_sipcc(problem, problem.centre_at_angle(1.0, 0.005), DeepestPointOracle(), settings)
    assert result.status is SipccStatus.MAX_ITERATIONS
    assert "max outer iterations" in result.reason
    metrics, passed = evaluate_success(
        problem, result.x, result.index_points, result.forces, settings.termination
    )
    assert not passed
    assert metrics == dataclasses.replace(result.metrics, step_norm=metrics.step_norm)
    k = result.returned_iteration
    assert k == -1 or result.history[k].balance_residual == pytest.approx(metrics.balance_residual)


def test_initial_index_points_join_the_first_set():
    """initial_index_points are instantiated at outer iteration 0 alongside the oracle's points."""
    problem = DiskInBowlProblem()
    initial = problem.offsets[[0, 10, 20]]
    records = []
    solve_sipcc(
        problem, problem.optimal_centre(), DeepestPointOracle(),
        SipccSettings(termination=TerminationSettings(max_outer_iterations=1)),
        initial_index_points=initial, callback=lambda r, s: records.append(r),
    )
    assert records[0].n_added >= 3


def test_bad_start_raises_input_error():
    """A start of the wrong size or with NaN is an InputError naming x0."""
    problem = DiskInBowlProblem()
    with pytest.raises(InputError, match="x0"):
        solve_sipcc(problem, np.zeros(3), DeepestPointOracle())
    with pytest.raises(InputError, match="x0"):
        solve_sipcc(problem, np.array([np.nan, 0.0]), DeepestPointOracle())

