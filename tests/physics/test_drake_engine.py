"""The Drake hold engine on small scenes whose physics is known (tests/physics/scenes.py).

Each scene goes through run_hold exactly as a grasp result does. Seconds each.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scenes import G, cradle_scene, free_cube_scene, pinch_scene

from sipcc_drake.physics import HoldSettings
from sipcc_drake.physics.drake_engine import run_hold
from sipcc_drake.physics.hold import hold_check

SETTINGS = HoldSettings()


def test_free_object_falls_as_half_g_t_squared(tmp_path):
    """A free cube falls 0.5 g t^2, within the stepping's first-order error (g dt t / 2 + 1e-6 m)."""
    duration = 0.08  # 3 cm: inside the 5 cm at which a settle gives the object up
    settings = dataclasses.replace(SETTINGS, settle_duration_s=duration)
    out = run_hold(free_cube_scene(tmp_path), settings, feed_forward=True, push=False)
    tolerance = 0.5 * G * settings.time_step_s * duration + 1e-6
    np.testing.assert_allclose(out["settle"]["translation_m"], 0.5 * G * duration**2, atol=tolerance)
    for t, translation, rotation in out["settle"]["trace"]:
        np.testing.assert_allclose(
            translation, 0.5 * G * t**2, atol=0.5 * G * settings.time_step_s * t + 1e-6
        )
        assert rotation < 1e-6
    assert out["settle"]["passed"] is False
    assert out["settle"]["duration_s"] == pytest.approx(duration)


def test_contract_fields(tmp_path):
    """run_hold returns every field of engine_contract.md with the documented types."""
    out = run_hold(
        free_cube_scene(tmp_path),
        dataclasses.replace(SETTINGS, settle_duration_s=0.02),
        feed_forward=False,
        push=False,
    )
    assert out["engine"] == "drake" and out["feed_forward"] is False and out["pushes"] == []
    for key in (
        "passed",
        "translation_m",
        "rotation_deg",
        "drift_translation_m",
        "drift_rotation_deg",
        "duration_s",
    ):
        assert key in out["settle"], key
    assert isinstance(out["wall_time_s"], float) and isinstance(out["notes"], list)


def test_sphere_in_fixed_cradle_stays_and_carries_its_weight(tmp_path):
    """A sphere resting in a fixed V of two pads stays (< 0.5 mm) and the pads carry its weight (0.1 %)."""
    scene = cradle_scene(tmp_path)
    out = run_hold(scene, SETTINGS, feed_forward=False, push=False)
    settle = out["settle"]
    assert settle["passed"], settle
    assert settle["translation_m"] < 5e-4 and settle["rotation_deg"] < 0.1
    np.testing.assert_allclose(
        settle["contact_force_N"], -scene.object.mass * scene.gravity_W, atol=1e-3 * scene.weight_N
    )


def test_a_link_with_two_collision_geometries_holds_as_two_links_do(tmp_path):
    """Both pads of the cradle as geometries of one link (the Panda's fingers have several): the
    model builds (each geometry its own name) and the sphere settles as in the two-link cradle."""
    scene = cradle_scene(tmp_path)
    left, right = scene.robot.links
    links = (left, dataclasses.replace(right, name=left.name))
    one_link = dataclasses.replace(scene, robot=dataclasses.replace(scene.robot, links=links))
    out = run_hold(one_link, SETTINGS, feed_forward=False, push=False)
    assert out["settle"]["passed"], out["settle"]
    np.testing.assert_allclose(
        out["settle"]["contact_force_N"], -scene.object.mass * scene.gravity_W, atol=1e-3 * scene.weight_N
    )


def test_cradle_resists_pushes_across_its_groove_not_along_it(tmp_path):
    """Pushed at half its weight, the cradled sphere stays against +-x (into a pad) and +-z, rolls along y."""
    out = run_hold(cradle_scene(tmp_path), SETTINGS, feed_forward=False, push=True)
    passed = {p["direction"]: p["passed"] for p in out["pushes"]}
    assert [p["direction"] for p in out["pushes"]] == ["+x", "-x", "+y", "-y", "+z", "-z"]
    assert passed == {"+x": True, "-x": True, "+y": False, "-y": False, "+z": True, "-z": True}
    for p in out["pushes"]:
        np.testing.assert_allclose(np.linalg.norm(p["force_N"]), 0.5 * 0.5 * G, rtol=1e-12)


@pytest.mark.parametrize("margin", [2.0, 1.25])
def test_pinched_cube_holds_above_its_friction_margin(tmp_path, margin):
    """A cube pressed on two sides with margin * m g / (2 mu) stays (SAP's friction creeps < 1 mm)."""
    mu, mass = 0.5, 0.1
    scene = pinch_scene(tmp_path, squeeze_N=margin * mass * G / (2 * mu), friction=mu, mass=mass)
    out = run_hold(scene, SETTINGS, feed_forward=True, push=False)
    assert out["settle"]["passed"], out["settle"]
    assert out["settle"]["translation_m"] < 1e-3


@pytest.mark.parametrize("margin", [0.8, 0.5])
def test_pinched_cube_slips_below_its_friction_margin(tmp_path, margin):
    """Pressed with less than m g / (2 mu), the cube slides out of the pinch."""
    mu, mass = 0.5, 0.1
    scene = pinch_scene(tmp_path, squeeze_N=margin * mass * G / (2 * mu), friction=mu, mass=mass)
    out = run_hold(scene, SETTINGS, feed_forward=True, push=False)
    assert not out["settle"]["passed"]
    assert out["settle"]["max_translation_m"] > 10 * SETTINGS.settle_translation_limit_m


def test_pinch_is_a_squeeze_and_cradle_a_cradle(tmp_path):
    """Without feed-forward the pinch drops its cube (a squeeze) while the cradle still holds (a cradle)."""
    (tmp_path / "pinch").mkdir()
    (tmp_path / "cradle").mkdir()
    pinch = hold_check(pinch_scene(tmp_path / "pinch", squeeze_N=2.0))
    assert pinch.held and pinch.verdicts[0].kind == "squeeze"
    cradle = hold_check(cradle_scene(tmp_path / "cradle"))
    assert cradle.held and cradle.verdicts[0].kind == "cradle"
    data = cradle.to_json()
    assert data["engines"]["drake"]["kind"] == "cradle" and data["disagreements"] == []


def test_non_convex_links_are_named(tmp_path):
    """A link made of two boxes 1 cm apart (hull 1.5 x its volume) is reported; a box is not."""
    import trimesh

    from sipcc_drake.physics import HoldLink
    from sipcc_drake.physics.drake_model import _concave_links

    box = trimesh.creation.box(extents=[0.01, 0.01, 0.01])
    apart = trimesh.util.concatenate([box, box.copy().apply_translation([0.02, 0.0, 0.0])])
    box.export(str(tmp_path / "box.obj"))
    apart.export(str(tmp_path / "apart.obj"))
    links = [
        HoldLink("box", tmp_path / "box.obj", np.eye(4)),
        HoldLink("apart", tmp_path / "apart.obj", np.eye(4)),
    ]
    (name, ratio), *rest = _concave_links(links)
    assert name == "apart" and rest == []
    np.testing.assert_allclose(ratio, 1.5, rtol=1e-6)
