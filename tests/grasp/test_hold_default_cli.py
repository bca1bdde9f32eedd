"""sipcc-grasp checks the hold by default: converged means the success test and a Drake settle.

--no-hold-check turns it off (the success test only), --hold-check is the default's explicit
form; the JSON says whether a check ran (settings.hold_check, hold_engine, hold_push; "hold"
null when none judged the result). The gripper on the sphere from its close start at 3 mm
geometry converges in a few iterations: it is the fast case.
"""

from __future__ import annotations

import json
import os
import signal
import sys

import pytest
from cli_checks import assert_clean_error

import apps.sipcc_grasp as sipcc_grasp
import sipcc_drake.physics

COARSE = ["--cloud-res", "3e-3", "--sdf-res", "3e-3"]
SPHERE = ["--object", "sphere", "--start", "close", "--max-iters", "60", *COARSE]


def test_hold_check_is_the_default_and_the_flags_parse():
    """No flag and --hold-check both check; --no-hold-check does not; giving both is exit 2."""
    parse = sipcc_grasp.build_parser().parse_args
    assert parse([]).hold_check is True and parse(["--hold-check"]).hold_check is True
    assert parse(["--no-hold-check"]).hold_check is False
    with pytest.raises(SystemExit) as e:
        parse(["--hold-check", "--no-hold-check"])
    assert e.value.code == 2


def test_default_run_is_judged_in_drake_without_mujoco(cli, tmp_path, monkeypatch):
    """Without any hold flag, and with MuJoCo absent (a Drake-only install), the converged attempt
    is settled in Drake: the JSON's hold is its report, the settings say so, and the run is
    converged (exit 0) exactly when the object settled, else rejected (exit 1)."""
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    monkeypatch.setitem(sys.modules, "sipcc_drake.physics.mujoco_engine", None)
    out_json = tmp_path / "r.json"
    code, out, err = cli(*SPHERE, "--restarts", "0", "--json", out_json)
    data = json.loads(out_json.read_text())
    assert data["status"] in ("converged", "rejected"), data["reason"]
    assert data["metrics"]["success"], data["reason"]  # the success test passed: the check judged it
    s = data["settings"]
    assert s["hold_check"] is True and s["hold_engine"] == "drake" and s["hold_push"] is False
    hold = data["hold"]
    assert list(hold["engines"]) == ["drake"] and hold["accepted_on"] == "settle" and "error" not in hold
    assert (data["status"] == "converged") == hold["settled"]
    assert code == (0 if hold["settled"] else 1), err
    assert ("hold check  held" if hold["settled"] else "hold check  did not hold") in out


def test_no_hold_check_runs_no_physics(cli, tmp_path, monkeypatch):
    """--no-hold-check: no verifier is made, the success test alone decides (converged, exit 0),
    and the JSON says no check ran: hold null, settings.hold_check false."""
    def no_verifier(*args, **kwargs):
        raise AssertionError("hold_verifier made although --no-hold-check was given")

    monkeypatch.setattr(sipcc_drake.physics, "hold_verifier", no_verifier)
    out_json = tmp_path / "r.json"
    code, out, err = cli(*SPHERE, "--restarts", "0", "--no-hold-check", "--json", out_json)
    data = json.loads(out_json.read_text())
    assert code == 0 and data["status"] == "converged", err + data["reason"]
    assert data["hold"] is None
    s = data["settings"]
    assert s["hold_check"] is False and s["hold_engine"] is None and s["hold_push"] is None
    assert "hold check  off (--no-hold-check)" in out


def test_a_run_that_does_not_converge_has_no_hold_report(cli, tmp_path):
    """With the check on, a run that never passed the success test is not simulated: hold null,
    settings.hold_check true, status max_iterations."""
    out_json = tmp_path / "r.json"
    code, _, _ = cli("--max-iters", "1", "--restarts", "0", "--json", out_json, *COARSE)
    data = json.loads(out_json.read_text())
    assert code == 1 and data["status"] == "max_iterations"
    assert data["hold"] is None and data["settings"]["hold_check"] is True


def test_an_absent_engine_is_refused_before_the_geometry(cli, monkeypatch):
    """--hold-engine mujoco where MuJoCo is not installed: exit 2 naming --hold-engine and the
    extra, before any case is prepared; --no-hold-check does not ask for it."""
    monkeypatch.setitem(sys.modules, "sipcc_drake.physics.mujoco_engine", None)

    def fail(*args, **kwargs):
        raise AssertionError("prepare_case called although the engine was known to be missing")

    monkeypatch.setattr(sipcc_grasp, "prepare_case", fail)
    code, _, err = cli("--hold-engine", "mujoco", *COARSE)
    assert_clean_error(code, err, "--hold-engine", "mujoco", "not available", "physics")
    code, _, err = cli("--hold-engine", "both", *COARSE)
    assert_clean_error(code, err, "--hold-engine", "mujoco", "not available")


def test_a_signal_during_the_hold_check_keeps_its_verdict_and_stops(cli, tmp_path, monkeypatch):
    """SIGTERM while an attempt is being settled: the check finishes (its verdict is kept, here
    "fell"), the next attempt stops at its first iteration, and the files are written: status
    rejected, exit 1, two attempts."""
    calls = []

    def fake_verifier(**kwargs):
        def verify(result):
            calls.append(result.status)
            os.kill(os.getpid(), signal.SIGTERM)  # arrives while the check runs
            return False, {"held": False, "settled": False, "accepted_on": "settle"}
        return verify

    monkeypatch.setattr(sipcc_drake.physics, "hold_verifier", fake_verifier)
    out_json = tmp_path / "r.json"
    code, _, err = cli(*SPHERE, "--restarts", "3", "--json", out_json)
    data = json.loads(out_json.read_text())
    assert calls == ["converged"], calls
    assert code == 1 and data["status"] == "rejected", err
    assert [a["status"] for a in data["attempts"]][0] == "rejected" and len(data["attempts"]) == 2
    assert data["attempts"][1]["iterations"] == 1
    assert data["hold"] == {"held": False, "settled": False, "accepted_on": "settle"}
