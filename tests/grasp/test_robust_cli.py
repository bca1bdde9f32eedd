"""sipcc-grasp --robust: bad values exit 2 naming the flag; a run writes the scenarios' JSON; the
hold check presses with a robust result's hold_contacts."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from cli_checks import assert_clean_error

from sipcc_drake.physics.scene import scene_from_result

COARSE = ["--cloud-res", "3e-3", "--sdf-res", "3e-3"]


@pytest.mark.parametrize("value, words", [
    ("-1", ["--robust", "> 0"]),
    ("nan", ["--robust", "> 0"]),
    ("missing_wrenches.json", ["wrench file", "missing_wrenches.json", "not found"]),
])
def test_bad_robust_value_exits_2(cli, value, words):
    """A scale <= 0 or not finite, or a missing wrench file: exit 2, one line, before any geometry."""
    code, out, err = cli("--robust", value, *COARSE)
    assert_clean_error(code, err, *words)
    assert "status" not in out


def test_malformed_wrench_file_exits_2(cli, tmp_path):
    """A wrench of 4 numbers: exit 2 naming the file and the entry."""
    path = tmp_path / "w.json"
    path.write_text(json.dumps({"wrenches": [[0, 0, 1], [1, 2, 3, 4]]}))
    code, _, err = cli("--robust", path, *COARSE)
    assert_clean_error(code, err, "w.json", "wrenches[1]", "3 or 6")


def test_robust_run_writes_every_scenario(cli, tmp_path):
    """--robust 0.5 for two iterations: the JSON has 7 scenarios (gravity and the six pushes of
    0.5 m g), the feed-forward rule, hold_contacts, settings.robust and the stages before the
    returned one (plain, direct, the ramp's), counted in the totals; a plain run has none."""
    out_json = tmp_path / "robust.json"
    code, _, _ = cli("--robust", "--max-iters", "2", "--restarts", "0", "--json", out_json, *COARSE)
    assert code == 1
    data = json.loads(out_json.read_text())
    robust = data["robust"]
    assert robust["n_scenarios"] == 7
    names = [s["name"] for s in robust["scenarios"]]
    assert names == ["gravity", "+x", "-x", "+y", "-y", "+z", "-z"]
    weight = data["object"]["mass"] * 9.8
    np.testing.assert_allclose(robust["scenarios"][1]["wrench_W"], [0.5 * weight, 0, 0, 0, 0, 0], atol=1e-12)
    assert robust["feed_forward"]["rule"] == "gravity_balanced_envelope"
    assert isinstance(data["hold_contacts"], list)
    assert data["settings"]["robust"]["scale"] == 0.5
    assert data["settings"]["robust"]["solve"] == {
        "from_plain": True, "direct_iterations": 15, "ramp": [0.2, 0.5, 1.0], "force_weight_factor": 10.0,
        "friction_margin": 0.1, "margin_ramp": [0.2], "margin_time_factor": 1.0,
        "other_plain_starts": 3, "capacity_distance": 1e-3, "capacity_tolerance": 0.01,
        "other_starts_time_factor": 1.0, "friction_margin_reached": 0.1}
    # two iterations cannot converge: plain, direct, then the ramp's stages, each of at most two;
    # no margin stage follows a robust solve that did not converge
    labels = [stage["stage"] for stage in data["stages"]]
    assert labels == ["plain", "direct", "ramp x0.2", "ramp x0.5"]
    assert all(1 <= stage["iterations"] <= 2 for stage in data["stages"]) and data["iterations"] <= 2
    assert data["total_iterations"] == data["iterations"] + sum(s["iterations"] for s in data["stages"])
    assert data["total_time_s"] == pytest.approx(data["time_s"] + sum(s["time_s"] for s in data["stages"]),
                                                 rel=1e-12)
    plain_json = tmp_path / "plain.json"
    cli("--max-iters", "1", "--restarts", "0", "--json", plain_json, *COARSE)
    plain = json.loads(plain_json.read_text())
    assert "robust" not in plain and "hold_contacts" not in plain and "robust" not in plain["settings"]
    assert "stages" not in plain


def test_hold_check_presses_with_hold_contacts(cli, tmp_path):
    """scene_from_result takes the feed-forward from hold_contacts when a result has them, else
    from contacts."""
    out_json = tmp_path / "plain.json"
    code, _, _ = cli("--restarts", "0", "--no-hold-check", "--json", out_json, *COARSE)
    data = json.loads(out_json.read_text())
    assert code == 0 and data["contacts"], data["reason"]
    plain_scene = scene_from_result(data)
    robust = copy.deepcopy(data)
    robust["hold_contacts"] = [{**c, "force_W": [2 * v for v in c["force_W"]]} for c in data["contacts"]]
    scene = scene_from_result(robust)
    assert len(scene.robot.contacts) == len(plain_scene.robot.contacts)
    for a, b in zip(scene.robot.contacts, plain_scene.robot.contacts):
        np.testing.assert_allclose(a.force_W, 2 * b.force_W, atol=1e-12)
