"""The sipcc-hold command line (apps/sipcc_hold.py) on a real coarse result, and its bad-input exits.

Exit 0 held, 1 did not hold, 2 bad input with one error line naming the problem and no traceback.
"""

from __future__ import annotations

import importlib.util
import json

import pytest
from cli_checks import assert_clean_error, run_main

from apps.sipcc_hold import main


@pytest.fixture
def cli(capsys):
    def run(*argv):
        return run_main(main, capsys, argv)

    return run


def test_cli_on_a_real_result_writes_the_documented_report(cli, coarse_result, tmp_path):
    """The exit code follows the verdict; the JSON has both runs with the contract's fields (hold_schema)."""
    path, _ = coarse_result
    out_json, out_html = tmp_path / "hold.json", tmp_path / "hold.html"
    code, out, err = cli(path, "--json", out_json, "--html", out_html)
    report = json.loads(out_json.read_text())
    assert code == (0 if report["held"] else 1), err
    assert report["schema_version"] == 1 and report["object"] == "sphere" and report["robot"] == "gripper"
    drake = report["engines"]["drake"]
    assert [run["feed_forward"] for run in drake["runs"]] == [True, False]
    assert drake["kind"] in ("cradle", "squeeze", "falls", "pushed_out")
    for run in drake["runs"]:
        assert run["engine"] == "drake" and run["pushes"] == []
        assert set(run["settle"]) >= {
            "passed",
            "translation_m",
            "rotation_deg",
            "drift_translation_m",
            "drift_rotation_deg",
            "duration_s",
        }
    assert report["settings"]["settle_duration_s"] == 2.0
    assert ("HELD" if report["held"] else "DID NOT HOLD") in out
    assert out_html.stat().st_size > 100_000 and "<html" in out_html.read_text()[:2000].lower()


def test_cli_no_feed_forward_runs_only_the_pd_hold(cli, coarse_result, tmp_path):
    """--no-feed-forward judges the PD hold alone, without a control run."""
    path, _ = coarse_result
    out_json = tmp_path / "hold.json"
    code, _, err = cli(path, "--no-feed-forward", "--json", out_json)
    report = json.loads(out_json.read_text())
    assert code in (0, 1), err
    runs = report["engines"]["drake"]["runs"]
    assert [run["feed_forward"] for run in runs] == [False] and report["engines"]["drake"]["kind"] is None


def test_cli_bad_inputs(cli, coarse_result, tmp_path):
    """A missing file, a broken result, a bad option value: exit 2, one line naming it."""
    path, data = coarse_result
    assert_clean_error(*cli(tmp_path / "missing.json")[::2], "missing.json")
    (tmp_path / "bad.json").write_text("{")
    assert_clean_error(*cli(tmp_path / "bad.json")[::2], "bad.json", "JSON")
    broken = dict(data, object={k: v for k, v in data["object"].items() if k != "mass"})
    (tmp_path / "broken.json").write_text(json.dumps(broken))
    assert_clean_error(*cli(tmp_path / "broken.json")[::2], "object.mass")
    assert_clean_error(*cli(path, "--push-scale", "-1")[::2], "--push-scale")
    assert_clean_error(*cli(path, "--time-step", "0")[::2], "--time-step")
    assert_clean_error(*cli(path, "--squeeze-stiffness", "0")[::2], "--squeeze-stiffness")
    code, _, err = cli(path, "--engine", "bullet")
    assert code == 2 and "bullet" in err


def test_cli_squeeze_flags_reach_the_settings(cli, coarse_result, monkeypatch):
    """--squeeze-stiffness K sets the squeeze gains (damping at the default's ratio, 5 ms);
    --position-hold turns the squeeze hold off (None); the default is HoldSettings'."""
    from sipcc_drake.errors import InputError
    from sipcc_drake.physics import HoldSettings

    path, _ = coarse_result
    seen = []

    def capture(result, settings, *args, **kwargs):
        seen.append(settings)
        raise InputError("captured")

    monkeypatch.setattr("apps.sipcc_hold.hold_check", capture)
    for argv in ((), ("--squeeze-stiffness", "30"), ("--position-hold",)):
        assert cli(path, *argv)[0] == 2
    default, thirty, position = seen
    assert default.squeeze_joint_stiffness == HoldSettings().squeeze_joint_stiffness
    assert thirty.squeeze_joint_stiffness == 30.0
    assert thirty.squeeze_joint_damping == pytest.approx(30.0 * 5e-3, rel=1e-12)
    assert position.squeeze_joint_stiffness is None


def test_html_without_the_drake_engine_names_the_argument_and_the_flag(cli, coarse_result, tmp_path):
    """The library blames its argument html_path (no CLI flag in its text); sipcc-hold says --html."""
    from sipcc_drake.errors import InputError
    from sipcc_drake.physics.hold import hold_check

    path, _ = coarse_result
    with pytest.raises(InputError) as error:
        hold_check(path, engine="mujoco", html_path=tmp_path / "replay.html")
    assert error.value.field == "html_path" and "--" not in str(error.value)
    assert "drake" in str(error.value)
    assert_clean_error(*cli(path, "--engine", "mujoco", "--html", tmp_path / "replay.html")[::2],
                       "--html", "needs engine 'drake'")


@pytest.mark.skipif(
    importlib.util.find_spec("sipcc_drake.physics.mujoco_engine") is not None,
    reason="the MuJoCo engine is installed here",
)
def test_cli_missing_engine_is_bad_input(cli, coarse_result):
    """Asking for an engine whose module is not there is exit 2 naming it."""
    path, _ = coarse_result
    assert_clean_error(*cli(path, "--engine", "mujoco")[::2], "mujoco", "not available")


def test_grasp_cli_hold_check_judges_the_converged_result(coarse_result, tmp_path, monkeypatch, capsys):
    """sipcc-grasp --hold-check runs the hold check on the converged result: the report is the JSON's
    'hold', and the run is 'converged' only when the object settled (else 'rejected', exit 1)."""
    from apps.sipcc_grasp import main as grasp_main

    monkeypatch.setenv("SIPCC_DRAKE_CACHE", str(coarse_result[0].parent / "cache"))  # warm from the fixture
    out = tmp_path / "r.json"
    code = grasp_main(
        ["--object", "sphere", "--start", "close", "--cloud-res", "3e-3", "--sdf-res", "3e-3",
         "--max-iters", "60", "--restarts", "0", "--json", str(out),
         "--hold-check", "--hold-engine", "mujoco"]
    )
    data = json.loads(out.read_text())
    assert data["status"] in ("converged", "rejected"), data["reason"]
    hold = data["hold"]
    assert hold["schema_version"] == 1 and "mujoco" in hold["engines"]
    assert hold["accepted_on"] == "settle"
    assert (data["status"] == "converged") == hold["settled"]
    assert code == (0 if hold["settled"] else 1)
    assert "hold check" in capsys.readouterr().out


def test_hold_verifier_refuses_an_unknown_engine_before_any_solve():
    """hold_verifier names a bad engine at once, not after a solve."""
    from sipcc_drake.errors import InputError
    from sipcc_drake.physics import hold_verifier

    with pytest.raises(InputError, match="bullet"):
        hold_verifier(engine="bullet")


def test_hold_verifier_presses_a_robust_result_with_its_squeeze(coarse_result):
    """The verifier sipcc-grasp runs by default checks a robust result (one naming hold_contacts)
    as sipcc-hold does: joints held with the squeeze gains; a plain result's scene is no squeeze."""
    import copy

    from sipcc_drake.physics import hold_verifier, scene_from_result
    from sipcc_drake.physics.settings import HoldSettings

    _, data = coarse_result

    class Result:  # what the verifier reads of a GraspResult: its JSON
        def __init__(self, data):
            self.data = data

        def to_json(self):
            return copy.deepcopy(self.data)

    robust = dict(copy.deepcopy(data), hold_contacts=copy.deepcopy(data["contacts"]))
    _, squeezed = hold_verifier()(Result(robust))
    assert squeezed["joint_hold"] == "squeeze" and squeezed["accepted_on"] == "settle"
    assert squeezed["settings"]["joint_stiffness"] == HoldSettings().squeeze_joint_stiffness
    assert not scene_from_result(data).squeeze  # a plain result keeps the stiff hold (no settle needed)
