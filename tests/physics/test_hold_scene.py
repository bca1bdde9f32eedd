"""Reading a grasp result into a HoldScene, the report's verdicts, and bad input naming its field."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import trimesh

import sipcc_drake.physics as physics
from sipcc_drake.errors import InputError
from sipcc_drake.physics import scene_from_result
from sipcc_drake.physics.hold import engine_names, engine_run_hold
from sipcc_drake.physics.report import EngineRun, EngineVerdict, HoldReport
from sipcc_drake.physics.scene import mesh_inertia


def test_exports():
    """Every name sipcc_drake.physics exports imports."""
    for name in physics.__all__:
        assert getattr(physics, name) is not None, name


def test_importing_physics_loads_no_drake():
    """The package imports without pydrake (the engines load it when run) in a fresh interpreter."""
    import subprocess
    import sys

    code = "import sys, sipcc_drake.physics; print(any(m.startswith('pydrake') for m in sys.modules))"
    assert (
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout.strip()
        == "False"
    )


def test_mesh_inertia_of_a_box_matches_the_formula(tmp_path):
    """A 0.1 x 0.2 x 0.3 m box of 2 kg: I_xx = m (b^2 + c^2) / 12, about its centre, to 1e-9."""
    path = tmp_path / "box.obj"
    trimesh.creation.box(extents=[0.1, 0.2, 0.3]).export(str(path))
    inertia = mesh_inertia(path, 2.0, np.zeros(3))
    expected = np.diag([2.0 * (0.04 + 0.09), 2.0 * (0.01 + 0.09), 2.0 * (0.01 + 0.04)]) / 12.0
    np.testing.assert_allclose(inertia, expected, atol=1e-9)
    shifted = mesh_inertia(path, 2.0, np.array([0.0, 0.0, 0.1]))  # parallel axis: + m d^2 about x and y
    np.testing.assert_allclose(
        np.diag(shifted), np.diag(expected) + 2.0 * 0.01 * np.array([1, 1, 0]), atol=1e-9
    )


def test_scene_from_result_reads_poses_and_contacts(coarse_result):
    """The scene has the result's object pose, mass, centre of mass, base pose, q and contacts."""
    path, data = coarse_result
    scene = scene_from_result(path)
    np.testing.assert_allclose(scene.object.X_WO, data["object"]["X_WO"], atol=1e-12)
    np.testing.assert_allclose(scene.object.com_W, data["object"]["com_W"], atol=1e-12)
    assert scene.object.mass == data["object"]["mass"]
    np.testing.assert_allclose(scene.robot.X_WBase[:3, 3], data["base"]["position"], atol=1e-12)
    assert scene.robot.joint_positions == data["q"]
    assert len(scene.robot.contacts) == len(data["contacts"])
    assert scene.friction == data["friction"]


def test_links_are_posed_by_x_wg_or_by_x_wl_in_older_results(coarse_result):
    """Each link's mesh frame G is posed by the result's X_WG; a result written before X_WG (only
    X_WL, the same pose under its first name) gives the same links."""
    _, data = coarse_result
    scene = scene_from_result(data)
    for link, entry in zip(scene.robot.links, data["links"]):
        np.testing.assert_allclose(link.X_WG, entry["X_WG"], atol=1e-12)
    older = copy.deepcopy(data)
    for entry in older["links"]:
        del entry["X_WG"]
    for a, b in zip(scene_from_result(older).robot.links, scene.robot.links):
        np.testing.assert_allclose(a.X_WG, b.X_WG, atol=1e-12)


def _broken(data, edit):
    data = copy.deepcopy(data)
    edit(data)
    return data


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda d: d["object"].pop("mass"), ["object.mass"]),
        (lambda d: d["object"].__setitem__("mass", -1.0), ["object.mass", "positive"]),
        (lambda d: d["object"].__setitem__("mesh", "/nonexistent/mesh.obj"), ["object.mesh", "no such file"]),
        (lambda d: d["object"].__setitem__("X_WO", [[1, 0, 0, 0]]), ["object.X_WO", "4x4"]),
        (
            lambda d: d["object"].__setitem__(
                "X_WO", [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
            ),
            ["object.X_WO", "rotation"],
        ),
        (lambda d: d["robot"].__setitem__("urdf", 3), ["robot.urdf", "file path"]),
        (lambda d: d["base"].__setitem__("position", [0, 0]), ["base.position", "3"]),
        (
            lambda d: d["contacts"][0].__setitem__("link", "no_such_link"),
            ["contacts[0].link", "no_such_link"],
        ),
        (lambda d: d.pop("gravity_W"), ["gravity_W"]),
        (lambda d: d.pop("links"), ["links"]),
        (lambda d: d["q"].__setitem__("a_proximal_joint", "x"), ["q.a_proximal_joint"]),
    ],
)
def test_bad_result_names_the_field(coarse_result, edit, words):
    """A malformed result raises InputError whose message names the field."""
    _, data = coarse_result
    with pytest.raises(InputError) as error:
        scene_from_result(_broken(data, edit))
    assert all(w in str(error.value) for w in words), str(error.value)


def test_unreadable_files(tmp_path):
    """A missing file, a file not JSON and a JSON not an object are InputErrors naming the file."""
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "list.json").write_text(json.dumps([1, 2]))
    for name in ("missing.json", "bad.json", "list.json"):
        with pytest.raises(InputError, match=name):
            scene_from_result(tmp_path / name)


def test_engine_names():
    """'both' means every engine; unknown names are InputErrors listing the choices."""
    assert engine_names("both") == ["drake", "mujoco"]
    assert engine_names("drake") == ["drake"]
    with pytest.raises(InputError, match="drake"):
        engine_names("bullet")
    with pytest.raises(InputError, match="bullet"):
        engine_run_hold("bullet")


def _run(engine, feed_forward, settle_passed, push_passed=()):
    return EngineRun.from_dict(
        {
            "engine": engine,
            "feed_forward": feed_forward,
            "settle": {
                "passed": settle_passed,
                "translation_m": 0.001 if settle_passed else 0.05,
                "rotation_deg": 0.5,
                "drift_translation_m": 0.0,
                "drift_rotation_deg": 0.0,
                "duration_s": 2.0,
            },
            "pushes": [
                {
                    "direction": d,
                    "force_N": [0.5, 0.0, 0.0],
                    "passed": p,
                    "translation_m": 0.001,
                    "rotation_deg": 0.1,
                }
                for d, p in zip(("+x", "-x"), push_passed)
            ],
            "wall_time_s": 1.0,
            "notes": [],
        }
    )


def test_kinds_and_disagreements():
    """Feed-forward and control runs classify the hold; two engines' differing verdicts are listed."""
    cradle = EngineVerdict("drake", _run("drake", True, True, (True, True)), _run("drake", False, True))
    squeeze = EngineVerdict("mujoco", _run("mujoco", True, True, (True, False)), _run("mujoco", False, False))
    falls = EngineVerdict("drake", _run("drake", True, False), _run("drake", False, False))
    assert (cradle.kind, squeeze.kind, falls.kind) == ("cradle", "squeeze", "falls")
    assert EngineVerdict("drake", _run("drake", True, True), None).kind is None
    report = HoldReport("r.json", "sphere", "gripper", (cradle, squeeze), {}, True, 2.0)
    assert not report.held  # mujoco's -x push failed
    found = report.disagreements
    assert any("settle without feed-forward" in d for d in found)
    assert any("push -x" in d for d in found)
    assert any("cradle vs squeeze" in d for d in found)
    data = report.to_json()
    assert data["disagreements"] == found and data["engines"]["mujoco"]["held"] is False
    json.dumps(data, allow_nan=False)


def test_contract_violation_is_named():
    """An engine dict missing a contract field is an InputError naming it."""
    with pytest.raises(InputError, match="settle"):
        EngineRun.from_dict({"engine": "x", "feed_forward": True})
