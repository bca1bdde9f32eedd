"""Restarts from perturbed starts (sipcc_drake/grasp/restarts.py)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from sipcc_drake.errors import InputError
from sipcc_drake.grasp.restarts import (
    RestartSettings,
    _perturbed,
    _StallDetector,
    solve_grasp_with_restarts,
)
from sipcc_drake.grasp.settings import default_grasp_solver_settings


@pytest.mark.parametrize(
    "field, value",
    [("max_restarts", -1), ("stall_window", 0), ("stall_gain", 0.0), ("stall_gain", 1.5),
     ("stall_rejections", 0), ("rpy_perturbation", -0.1), ("position_perturbation", -1.0),
     ("restart_oracle", "KNN"), ("approach_force_iterations", 0)],
)
def test_bad_restart_settings_name_the_field(field, value):
    """Each out-of-range setting raises InputError naming that field."""
    with pytest.raises(InputError, match=field):
        RestartSettings(**{field: value})


class _Metrics:
    def __init__(self, score):
        self.score = score

    def scaled_violation(self, termination):
        return self.score


def _feed(detector, scores, accepted=None):
    """Feed scores as outer iterations (line searches accepted unless ``accepted[k]`` is False);
    the iteration count at which it asked to stop (or None)."""
    for k, score in enumerate(scores):
        ok = True if accepted is None else accepted[k]
        if detector(SimpleNamespace(passed=False, accepted=ok), SimpleNamespace(metrics=_Metrics(score))):
            return k + 1
    return None


def test_stall_detector_stops_after_rejected_line_searches_once_the_approach_is_over():
    """Five rejected line searches in a row stop an attempt after the approach, not during it."""
    restart = RestartSettings(max_restarts=1, stall_window=10, stall_min_iterations=20, stall_rejections=5)
    term = default_grasp_solver_settings().termination
    approaching = _StallDetector(restart, term, None)
    assert _feed(approaching, [100.0] * 30, accepted=[False] * 30) is None  # score never fell
    stuck = _StallDetector(restart, term, None)
    scores = [100.0, 90.0, 80.0] + [70.0] * 20
    accepted = [True] * 4 + [False] * 19
    assert _feed(stuck, scores, accepted) == 9 and stuck.stalled  # iterations 5..9 rejected
    mixed = _StallDetector(restart, term, None)
    accepted = ([False] * 4 + [True]) * 4
    assert _feed(mixed, [100.0 * 0.5 ** (k / 5) for k in range(20)], [True] + accepted[1:]) is None


def test_stall_detector_stops_a_flat_run_and_spares_an_improving_one():
    """A flat score stops at stall_min_iterations; a score halving every 5 iterations never stops."""
    restart = RestartSettings(max_restarts=1, stall_window=10, stall_min_iterations=20, stall_gain=0.5)
    term = default_grasp_solver_settings().termination
    flat = _StallDetector(restart, term, None)
    assert _feed(flat, [100.0] * 50) is None  # never left the approach: no stall
    stuck = _StallDetector(restart, term, None)
    assert _feed(stuck, [100.0] * 25 + [50.0] * 30) == 36 and stuck.stalled  # window counted from k = 25
    early = _StallDetector(restart, term, None)
    assert _feed(early, [100.0, 50.0] + [40.0] * 40) == 20  # not before stall_min_iterations
    improving = _StallDetector(restart, term, None)
    assert _feed(improving, [100.0 * 0.5 ** (k / 5) for k in range(60)]) is None
    assert not improving.stalled


def _feed_loads(restart, carried, iterations=60):
    """Feed a flat score of 100 for up to ``iterations`` outer iterations, a contact carrying 1 N in the k
    for which carried(k): (the iteration count at which it asked to stop or None, why, since)."""
    detector = _StallDetector(restart, default_grasp_solver_settings().termination, None, weight=1.0)
    loaded = np.zeros((4, 7))
    loaded[1, 6] = 1.0
    for k in range(iterations):
        record = SimpleNamespace(passed=False, accepted=True, step_norm=1e-3)
        if detector(record, SimpleNamespace(metrics=_Metrics(100.0), Z=loaded if carried(k) else 0 * loaded)):
            return k + 1, detector.why, detector.since
    return None, None, detector.since


def test_force_ends_the_approach_for_the_score_rule():
    """With approach_force_iterations 1, a flat score with a contact carrying force from iteration 3
    stalls ("score") stall_window iterations later, not before stall_min_iterations; without force
    it is still approaching."""
    restart = RestartSettings(max_restarts=1, stall_window=10, stall_min_iterations=15,
                              stall_no_force_window=None, stall_no_force_iterations=None,
                              approach_force_iterations=1)

    def run(force_from):
        stop, why, _ = _feed_loads(restart, lambda k: force_from is not None and k >= force_from)
        return stop, why

    assert run(3) == (14 + 1, "score")  # approach over at k = 3, window of 10 ends at k = 13 < 15
    assert run(8) == (8 + 10 + 1, "score")
    assert run(None) == (None, None)


def test_a_few_loaded_iterations_do_not_end_the_approach():
    """With approach_force_iterations 10, loads in 6 scattered iterations (a finger brushing the
    object on its way in) leave the attempt approaching; a load kept from iteration 20 ends the
    approach at its 10th loaded iteration (the 4th of the kept load, k = 23), and the score rule
    stops the attempt a stall window later."""
    restart = RestartSettings(max_restarts=1, stall_window=10, stall_min_iterations=15,
                              stall_no_force_window=None, stall_no_force_iterations=None,
                              approach_force_iterations=10)
    brushes = {3, 4, 5, 6, 12, 13}

    def run(kept_from):
        return _feed_loads(restart, lambda k: k in brushes or (kept_from is not None and k >= kept_from))

    assert run(None) == (None, None, None)
    assert run(20) == (23 + 10 + 1, "score", 23)


def test_stall_detector_passes_the_user_stop_through():
    """A user callback returning True stops the attempt and is recorded as the user's stop."""
    restart = RestartSettings(max_restarts=1)
    detector = _StallDetector(restart, default_grasp_solver_settings().termination, lambda rec, st: True)
    assert _feed(detector, [1.0]) == 1
    assert detector.user_stopped and not detector.stalled


def test_perturbed_start_moves_only_the_base_and_stays_in_limits(coarse_sphere):
    """Attempt 0 is the start itself; later attempts differ in base entries only, within the joint limits."""
    prepared, _ = coarse_sphere
    setup, q = prepared.setup, prepared.q_start
    restart = RestartSettings(max_restarts=2, rpy_perturbation=0.1, position_perturbation=0.02, seed=4)
    assert np.array_equal(_perturbed(setup, q, restart, 0), q)
    q1 = _perturbed(setup, q, restart, 1)
    assert np.array_equal(q1, _perturbed(setup, q, restart, 1))  # deterministic
    names = setup.scene.q_names()
    changed = {names[i] for i in np.flatnonzero(q1 != q)}
    assert changed and changed <= {"base_roll", "base_pitch", "base_yaw", "base_x", "base_y", "base_z"}
    lower, upper = setup.scene.joint_limits()
    assert np.all(q1 >= lower) and np.all(q1 <= upper)


def test_attempts_share_the_iteration_budget_and_are_reported(coarse_sphere):
    """Forced stalls give several attempts whose iterations add up within --max-iters, listed in the JSON."""
    prepared, _ = coarse_sphere
    settings = prepared.solver_settings(max_iters=30)
    restart = RestartSettings(max_restarts=2, stall_window=1, stall_min_iterations=2, stall_gain=1e-12)
    result = solve_grasp_with_restarts(prepared.setup, prepared.q_start, restart=restart, settings=settings)
    attempts = result.attempts
    assert len(attempts) >= 2
    assert sum(a["iterations"] for a in attempts) <= 30
    assert all(a["status"] == "stalled" for a in attempts[:-1])
    data = result.to_json()
    assert data["total_iterations"] == sum(a["iterations"] for a in attempts)
    assert data["attempts"][0]["q_initial"] == pytest.approx(list(prepared.q_start))
    assert data["attempts"][1]["q_initial"] != pytest.approx(list(prepared.q_start))
    if result.converged:
        assert data["status"] == "converged"
    else:  # never the detector's own "stopped": the budget or the last attempt decides
        assert data["status"] in ("max_iterations", "time_limit")
        assert "none converged" in data["reason"]


@pytest.mark.parametrize("restart_oracle, later", [("GSO", "GSO"), (None, "LSO")])
def test_attempts_after_a_stall_use_the_restart_oracle(coarse_sphere, restart_oracle, later):
    """The first attempt uses the oracle asked for; the later ones the restart oracle (None: the same)."""
    prepared, _ = coarse_sphere
    settings = prepared.solver_settings(max_iters=30)
    restart = RestartSettings(max_restarts=2, stall_window=1, stall_min_iterations=2, stall_gain=1e-12,
                              restart_oracle=restart_oracle)
    result = solve_grasp_with_restarts(prepared.setup, prepared.q_start, restart=restart, oracle="LSO",
                                       settings=settings)
    oracles = [a["oracle"] for a in result.attempts]
    assert len(oracles) >= 2 and oracles[0] == "LSO" and set(oracles[1:]) == {later}
    assert result.to_json()["settings"]["restart"]["restart_oracle"] == restart_oracle


def test_interrupt_in_a_later_attempt_says_interrupted(coarse_sphere):
    """Ctrl-C (or SIGTERM) during attempt 1 ends the restarts with status interrupted, whichever
    attempt's iterate is returned; the attempts list shows both."""
    prepared, _ = coarse_sphere
    settings = prepared.solver_settings(max_iters=30)
    restart = RestartSettings(max_restarts=2, stall_window=1, stall_min_iterations=2, stall_gain=1e-12)
    starts = []

    def interrupt_attempt_1(record, state):
        if record.k == 0:
            starts.append(record)
        if len(starts) == 2:
            raise KeyboardInterrupt

    result = solve_grasp_with_restarts(prepared.setup, prepared.q_start, restart=restart, settings=settings,
                                       callback=interrupt_attempt_1)
    assert [a["status"] for a in result.attempts] == ["stalled", "interrupted"]
    assert result.status == "interrupted" and "interrupted" in result.to_json()["reason"]


def test_a_rejecting_verification_restarts_and_is_reported(coarse_sphere):
    """A verifier that rejects the first converged attempt makes the next attempt run; one that
    rejects all makes the result 'rejected' (not converged), with every report kept."""
    prepared, _ = coarse_sphere
    calls = []

    def reject_first(result):
        calls.append(result.total_iterations)
        return len(calls) > 1, {"held": len(calls) > 1, "call": len(calls)}

    settings = prepared.solver_settings(max_iters=120)
    restart = RestartSettings(max_restarts=2)
    result = solve_grasp_with_restarts(prepared.setup, prepared.q_start, restart=restart, settings=settings,
                                       verify=reject_first)
    assert len(calls) == 2 and result.converged
    assert [a["status"] for a in result.attempts][0] == "rejected"
    assert result.verification == {"held": True, "call": 2}
    assert result.to_json()["hold"] == {"held": True, "call": 2}

    never = solve_grasp_with_restarts(prepared.setup, prepared.q_start, settings=settings,
                                      restart=RestartSettings(max_restarts=1),
                                      verify=lambda r: (False, {"held": False}))
    assert never.status == "rejected" and not never.converged
    assert "verification rejected" in never.sipcc.reason
    single = solve_grasp_with_restarts(prepared.setup, prepared.q_start, settings=settings,
                                       restart=RestartSettings(max_restarts=0),
                                       verify=lambda r: (False, {"held": False}))
    assert single.status == "rejected" and single.to_json()["hold"] == {"held": False}


def test_a_new_stage_starts_the_stall_rules_afresh():
    """A staged robust solve's next stage: without new_stage, a second stage at a higher score is
    stopped after 9 iterations (its window still holds the first stage's falling scores); after
    new_stage the same stage runs on as a fresh attempt would."""
    restart = RestartSettings(max_restarts=1, stall_window=10, stall_min_iterations=15, stall_gain=0.5)
    term = default_grasp_solver_settings().termination
    detector = _StallDetector(restart, term, None)
    assert _feed(detector, [100.0 * 0.5 ** k for k in range(20)]) is None  # a stage that converges
    assert _feed(detector, [50.0] * 15) == 9 and detector.stalled
    detector.new_stage()  # the stall of a stage that a later one replaces is not the attempt's
    assert not detector.stalled and detector.why is None
    detector = _StallDetector(restart, term, None)
    _feed(detector, [100.0 * 0.5 ** k for k in range(20)])
    detector.new_stage()
    assert _feed(detector, [50.0] * 15) is None
    assert not detector.stalled
