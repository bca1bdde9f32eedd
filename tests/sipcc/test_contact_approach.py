"""The contact-approach part (parts/contact_approach.py), on the V-cradle whose optimum is known.

The stall it exists for: an oracle whose points cannot carry the disk's weight (the disk's top,
where a push only presses it down) leaves the elastic MPCC no reason to move the cradle, so the
loop repeats one zero step until its iteration limit.
"""

import numpy as np
from problems import DiskInCradleProblem
from tolerances import VALUE_ATOL

from sipcc_drake.sipcc import (
    ContactApproachSettings,
    ExchangeSettings,
    FullStepQueueSettings,
    LineSearchSettings,
    MpccSettings,
    Oracle,
    SipccSettings,
    SipccStatus,
    TerminationSettings,
    build_mpcc,
    loop_parts,
    prepare_mpcc,
    solve_sipcc,
)
from sipcc_drake.sipcc.evaluation import ExtraConstraints, evaluate_point
from sipcc_drake.sipcc.mpcc import MpccStep
from sipcc_drake.sipcc.parts import ContactApproach, Iterate, LoopContext, StepOutcome

#: m: where the cradle's apex stands below its optimum at the start (every wall 15 mm apart).
_DROP = 0.03


class TopPointsOracle(Oracle):
    """Proposes the disk's top point for each wall: a push there never lifts the disk."""

    name = "top points"

    def propose(self, problem, query):
        return np.array([[0.0, problem.rho, 0.0], [0.0, problem.rho, 1.0]])


def _settings(approach: bool, max_iterations: int = 40) -> SipccSettings:
    return SipccSettings(
        mpcc=MpccSettings(aggregate_elastic_weight=100.0),
        line_search=LineSearchSettings(stay_on_failure=True),
        full_step_queue=FullStepQueueSettings(enabled=True),
        exchange=ExchangeSettings(distance_threshold=2e-3, force_threshold=1e-3),
        termination=TerminationSettings(max_outer_iterations=max_iterations),
        contact_approach=ContactApproachSettings(enabled=approach, weight=1.0, contact_distance=2e-3),
    )


def test_a_stall_apart_repeats_without_the_part_and_reaches_the_optimum_with_it():
    """From 30 mm below, the top-points oracle stalls the loop at its start; with the approach the
    cradle rises onto the disk, the full-step queue finds the true contacts and the run converges
    at the closed-form apex."""
    problem = DiskInCradleProblem()
    x0 = problem.optimal_apex() - np.array([0.0, _DROP])
    stalled = solve_sipcc(problem, x0, TopPointsOracle(), _settings(approach=False))
    assert stalled.status == SipccStatus.MAX_ITERATIONS
    np.testing.assert_allclose(stalled.x, x0, atol=VALUE_ATOL)  # never moved
    held = solve_sipcc(problem, x0, TopPointsOracle(), _settings(approach=True))
    assert held.status == SipccStatus.CONVERGED
    np.testing.assert_allclose(held.x, problem.optimal_apex(), atol=1e-6)
    assert held.metrics.balance_residual < 1e-6


def test_the_part_is_off_in_the_paper_settings():
    """SipccSettings() (the paper's loop) runs no contact approach; enabling it adds the part last."""
    assert not SipccSettings().contact_approach.enabled
    assert not any(isinstance(p, ContactApproach) for p in loop_parts(SipccSettings()))
    assert isinstance(loop_parts(_settings(approach=True))[-1], ContactApproach)


def test_the_approach_cost_is_the_weighted_sum_of_the_index_distances():
    """The MPCC's "approach" cost at x is weight * sum_i g(x, y_i), with that sum's gradient."""
    problem = DiskInCradleProblem()
    x = problem.optimal_apex() - np.array([0.01, _DROP])
    Y = TopPointsOracle().propose(problem, None)
    mpcc = build_mpcc(problem, x, Y, np.zeros((2, 3)), 1e-2, MpccSettings(), approach_weight=2.5)
    g, Jg = problem.constraint(x, Y)
    cost = mpcc.bindings["approach"].evaluator()
    np.testing.assert_allclose(cost.Eval(x)[0], 2.5 * g.sum(), atol=VALUE_ATOL)
    assert "approach" not in build_mpcc(problem, x, Y, np.zeros((2, 3)), 1e-2, MpccSettings()).bindings
    # re-centring keeps the program only while the approach cost stays on (its weight updated)
    assert prepare_mpcc(mpcc, problem, x, Y, np.zeros((2, 3)), 1e-2, MpccSettings(),
                        approach_weight=1.0) is mpcc
    assert mpcc.approach_evaluator.weight == 1.0
    assert prepare_mpcc(mpcc, problem, x, Y, np.zeros((2, 3)), 1e-2, MpccSettings()) is not mpcc


def _stalled_iterate(problem, ctx, x, Y):
    ev = evaluate_point(problem, x, Y, np.zeros((len(Y), 3)), ctx.extra)
    metrics, passed = ctx.assess(ev, 0.0)
    return Iterate(x, Y, ev.Z, ev, metrics, passed, 0.0)


def _outcome(x_d, Y):
    step = MpccStep(x_d=x_d, Z_d=np.zeros((len(Y), 3)), status="solved", info=1, success=True, time_s=0.0,
                    evaluator_calls=0, solver="snopt")
    return StepOutcome(k=0, Y=Y, step=step, search=None)


def test_an_approach_step_is_taken_only_when_it_does_not_penetrate():
    """Stalled apart twice at the same x and index set, the part activates (once is not enough,
    nor ever beyond max_distance); a step toward the disk that stays clear is then taken, one that
    would push the walls 20 mm into the disk at every trial length is not."""
    problem = DiskInCradleProblem()
    termination = TerminationSettings()
    ctx = LoopContext(problem, ExtraConstraints(problem), termination, evaluate_point,
                      lambda fn, *a: fn(*a))
    x = problem.optimal_apex() - np.array([0.0, _DROP])
    Y = TopPointsOracle().propose(problem, None)
    part = ContactApproach(ContactApproachSettings())
    stalled = _stalled_iterate(problem, ctx, x, Y)
    far_off = ContactApproach(ContactApproachSettings(max_distance=0.01))  # every wall 15 mm off
    for _ in range(3):
        assert far_off.on_acceptance(ctx, stalled) is stalled and not far_off.active
    assert part.on_acceptance(ctx, stalled) is stalled and not part.active
    assert part.mpcc_weights(0) == {}
    assert part.on_acceptance(ctx, stalled) is stalled and part.active
    assert part.mpcc_weights(0) == {"approach_weight": 1.0}
    part.after_line_search(ctx, _outcome(x + np.array([0.0, 0.01]), Y))  # 10 mm up: still clear
    taken = part.on_acceptance(ctx, stalled)
    np.testing.assert_allclose(taken.x, x + np.array([0.0, 0.01]), atol=VALUE_ATOL)
    assert taken.ev.g.min() < stalled.ev.g.min()
    part.after_line_search(ctx, _outcome(x + np.array([0.0, 8 * _DROP]), Y))  # deep at 1, 1/2, 1/4
    assert part.on_acceptance(ctx, stalled) is stalled
