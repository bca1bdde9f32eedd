"""The hold check of a robust result: its joints held softly enough that the squeeze reaches the contacts.

Joint hold and contact act as springs in series: the feed-forward presses the contact only when
the joint is the softer of the two (HoldSettings.squeeze_joint_stiffness). The pinch of
tests/physics/scenes.py shows it: prismatic pads, each pressed with 3 N. Seconds each.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
from scenes import G, pinch_scene

from sipcc_drake.errors import InputError
from sipcc_drake.physics import HoldSettings, scene_from_result
from sipcc_drake.physics.drake_engine import run_hold
from sipcc_drake.physics.hold import hold_check

SQUEEZE_N = 3.0
#: N/m: a position hold far stiffer than the pads' hydroelastic contact (about 4e4 N/m)
STIFF = 1e8
SETTINGS = dataclasses.replace(HoldSettings(), settle_duration_s=0.5, joint_stiffness=STIFF,
                               joint_damping=STIFF * 5e-3)


def _pad_normal_forces(out: dict) -> list[float]:
    """The settled normal force of each pad on the cube (along x), N."""
    return [abs(f[0]) for f in out["settle"]["contact_force_by_link_N"].values()]


def test_held_as_swaps_the_joint_gains_only_for_a_squeeze():
    """A plain scene keeps joint_stiffness; a robust one gets the squeeze gains; None turns that off."""
    settings = HoldSettings()
    assert settings.held_as(False) is settings
    robust = settings.held_as(True)
    assert robust.joint_stiffness == settings.squeeze_joint_stiffness
    assert robust.joint_damping == settings.squeeze_joint_damping
    off = dataclasses.replace(settings, squeeze_joint_stiffness=None)
    assert off.held_as(True).joint_stiffness == settings.joint_stiffness


def test_bad_squeeze_stiffness_names_the_field():
    """A squeeze stiffness that is not > 0 is bad input naming squeeze_joint_stiffness."""
    with pytest.raises(InputError, match="squeeze_joint_stiffness"):
        HoldSettings(squeeze_joint_stiffness=0.0)


def test_a_result_with_hold_contacts_is_a_squeeze(coarse_result):
    """scene_from_result marks a result naming hold_contacts (a robust one) as a squeeze, else not."""
    _, data = coarse_result
    assert scene_from_result(data).squeeze is False
    robust = copy.deepcopy(data)
    robust["hold_contacts"] = copy.deepcopy(data["contacts"])
    assert scene_from_result(robust).squeeze is True


def test_stiff_joints_mute_the_squeeze_and_the_squeeze_hold_passes_it_on(tmp_path):
    """Under a position hold 1e8 N/m stiff the pads press with little more than friction's minimum
    m g / (2 mu) (the feed-forward goes into the joints); under the squeeze hold (100 N/m) they
    press with their 3 N feed-forward, to 2 %."""
    scene = pinch_scene(tmp_path, SQUEEZE_N, friction=0.5, mass=0.1)
    stiff = run_hold(scene, SETTINGS, feed_forward=True, push=False)
    minimum = 0.1 * G / (2 * 0.5)
    assert max(_pad_normal_forces(stiff)) < 0.5 * SQUEEZE_N
    assert min(_pad_normal_forces(stiff)) > 0.9 * minimum
    soft = run_hold(scene, SETTINGS.held_as(True), feed_forward=True, push=False)
    np.testing.assert_allclose(_pad_normal_forces(soft), SQUEEZE_N, rtol=0.02)


def test_hold_check_holds_a_squeeze_with_the_squeeze_gains(tmp_path):
    """hold_check of a squeeze scene runs it with the squeeze gains, reports them and joint_hold
    "squeeze"; a plain scene keeps the position hold."""
    scene = dataclasses.replace(pinch_scene(tmp_path, SQUEEZE_N), squeeze=True)
    report = hold_check(scene, SETTINGS, "drake", control=False)
    assert report.held and report.joint_hold == "squeeze"
    assert report.settings["joint_stiffness"] == SETTINGS.squeeze_joint_stiffness
    assert report.to_json()["joint_hold"] == "squeeze"
    plain = hold_check(dataclasses.replace(scene, squeeze=False), SETTINGS, "drake", control=False)
    assert plain.joint_hold == "position" and plain.settings["joint_stiffness"] == STIFF
