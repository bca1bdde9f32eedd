"""sipcc-grasp --hand and --start auto, the box, and the restart rule for runs in which nothing pushes.

Coarse (3 mm) geometry in the session's cache. One solve: the gripper holding the box.
"""

from __future__ import annotations

import json
import shutil
from types import SimpleNamespace

import numpy as np
from cli_checks import assert_clean_error
from grasp_paths import load_checker

from sipcc_drake.grasp.restarts import RestartSettings, _StallDetector
from sipcc_drake.models import models_dir

COARSE = ["--cloud-res", "3e-3", "--sdf-res", "3e-3"]
GRIPPER_HAND = str(models_dir() / "hands" / "gripper.json")


def test_the_gripper_holds_the_box_from_auto_with_its_hand_file(cli, tmp_path):
    """--hand gripper.json --object box (start auto, the default) converges within the CLI's default
    budget (100 outer iterations over all attempts); the checker agrees. With the edge rows at 20
    degrees it takes 4 attempts and 94 iterations at this 3 mm resolution (at 10 degrees it fit 80).
    --no-hold-check: the budget of the success test is what is tested here."""
    out = tmp_path / "box.json"
    code, stdout, err = cli("--object", "box", "--hand", GRIPPER_HAND, *COARSE, "--no-hold-check",
                            "--json", out)
    assert code == 0, stdout + err
    data = json.loads(out.read_text())
    assert data["status"] == "converged"
    assert data["settings"]["case"]["start"] == "auto" and data["settings"]["case"]["hand"] == GRIPPER_HAND
    hand = data["settings"]["hand"]
    assert hand["inferred"] is False and hand["start_candidates"][0]["label"] == "side+y/closing-x"
    assert data["settings"]["self_collision_ignored"] == []
    report = load_checker()(data)
    assert report.passed, report.failures


def test_bad_hand_files_are_one_line_errors(cli, tmp_path):
    """A missing file, bad JSON and an unknown joint each exit 2 naming --hand's file and the field."""
    code, _, err = cli("--hand", tmp_path / "nope.json", *COARSE)
    assert_clean_error(code, err, "hand description", "not found")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"palm": {"frame": "palm"}, "open_posture": {"a_medial": 0.1}}))
    code, _, err = cli("--hand", bad, *COARSE)
    assert_clean_error(code, err, "bad.json", "open_posture", "a_medial")
    bad.write_text(json.dumps({"palm": {"frame": "palm", "approach": [0, 0, 1], "closing": [0, 0, 1]}}))
    code, _, err = cli("--hand", bad, *COARSE)
    assert_clean_error(code, err, "bad.json", "palm.closing", "perpendicular")


def test_without_a_hand_the_inferred_one_is_printed_and_usable(cli, tmp_path):
    """A robot with no sidecar and no --hand: stderr carries a JSON description that --hand accepts."""
    src = models_dir() / "gripper"
    shutil.copy(src / "gripper.urdf", tmp_path / "hand.urdf")
    (tmp_path / "meshes").symlink_to(src / "meshes")
    code, _, err = cli("--robot", tmp_path / "hand.urdf", "--object", "box", *COARSE, "--max-iters", "1",
                       "--restarts", "0")
    assert code in (0, 1), err
    assert "inferred this hand description" in err
    text = err[err.index("{"):err.rindex("}") + 1]
    inferred = json.loads(text)
    assert inferred["palm"]["link"] == "palm"
    path = tmp_path / "inferred.json"
    path.write_text(text)
    code, _, err = cli("--robot", tmp_path / "hand.urdf", "--hand", path, "--object", "box", *COARSE,
                       "--max-iters", "1", "--restarts", "0")
    assert code in (0, 1), err
    assert "inferred" not in err


def test_auto_without_a_palm_needs_a_named_close_start(cli, tmp_path):
    """A robot whose description gives no palm and no fingertips: auto is refused with a clear line."""
    (tmp_path / "brick.urdf").write_text(
        '<robot name="brick"><link name="b"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" '
        'ixy="0" ixz="0" iyz="0"/></inertial><collision><geometry><mesh filename="'
        f'{models_dir() / "gripper" / "meshes" / "palm_collision.obj"}"/></geometry></collision></link>'
        '</robot>')
    code, _, err = cli("--robot", tmp_path / "brick.urdf", *COARSE)
    assert_clean_error(code, err, "cannot infer a hand description", "--hand")


def _run_detector(Z, step_norm, n, settings=RestartSettings()):
    detector = _StallDetector(settings, termination=None, user=None, weight=3.0)
    metrics = SimpleNamespace(scaled_violation=lambda term: 100.0)
    for k in range(n):
        record = SimpleNamespace(passed=False, accepted=True, step_norm=step_norm)
        if detector(record, SimpleNamespace(metrics=metrics, Z=Z)):
            return k + 1, detector.why
    return None, None


def test_an_attempt_where_nothing_pushes_and_nothing_moves_stalls():
    """No force and a zero step: stalled after stall_no_force_window iterations ("no force")."""
    assert _run_detector(np.zeros((5, 7)), 0.0, 50) == (10, "no force")


def test_an_approach_that_moves_is_given_time_and_force_turns_the_rule_off():
    """Moving without force stalls only at stall_no_force_iterations; any force and the rule is off:
    a force kept from the start ends the approach at its approach_force_iterations-th iteration,
    and a flat score stalls on the score rule a stall window later."""
    assert _run_detector(np.zeros((5, 7)), 1e-3, 60) == (40, "no force")
    pushing = np.zeros((5, 7))
    pushing[0, 6] = 1.0
    defaults = RestartSettings()
    stall_at = defaults.approach_force_iterations + defaults.stall_window
    assert _run_detector(pushing, 0.0, 60) == (stall_at, "score")
    off = RestartSettings(stall_no_force_window=None, stall_no_force_iterations=None)
    assert _run_detector(np.zeros((5, 7)), 0.0, 60, off) == (None, None)


def test_restarts_take_the_auto_candidates_in_turn(grasp_cache):
    """Forced stalls: attempt i starts, unperturbed, from auto candidate i, and says which."""
    from sipcc_drake.grasp.case import GraspCase, prepare_case
    from sipcc_drake.grasp.restarts import solve_grasp_with_restarts

    prepared = prepare_case(GraspCase(object="sphere", cloud_res=3e-3, sdf_res=3e-3), cache_dir=grasp_cache)
    restart = RestartSettings(max_restarts=2, stall_window=1, stall_min_iterations=2, stall_gain=1e-12)
    result = solve_grasp_with_restarts(prepared.setup, prepared.q_start, restart=restart,
                                       settings=prepared.solver_settings(max_iters=30),
                                       next_start=prepared.next_start)
    attempts = result.attempts
    assert len(attempts) >= 2 and "start" not in attempts[0]
    for i, attempt in enumerate(attempts[1:], start=1):
        assert attempt["start"] == prepared.candidates[i].label
        np.testing.assert_allclose(attempt["q_initial"], prepared.next_start(i)[1], atol=1e-12)
