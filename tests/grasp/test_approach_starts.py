"""grasp.approach_starts: starts from any side of the object (approach:AZ:EL:ROLL:GAP)."""

from __future__ import annotations

import numpy as np
import pytest

from sipcc_drake.errors import InputError
from sipcc_drake.grasp.approach_starts import (
    approach_frame,
    parse_approach_start,
    random_approaches,
)
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.sweep_starts import approach_direction, lone_finger_direction

COARSE = 3e-3


@pytest.mark.parametrize("azimuth, elevation, roll, angle", [
    (180.0, 0.0, 0.0, 0.0), (0.0, 90.0, 0.0, 90.0), (0.0, 0.0, 180.0, 180.0), (0.0, -90.0, 180.0, 270.0),
    (180.0, 45.0, 0.0, 45.0)])
def test_approach_frame_matches_the_circle(azimuth, elevation, roll, angle):
    """Approach starts in the x-z plane have the circle start's palm and finger axes (roll 180 puts the
    lone finger underneath, as the circle does between 90 and 270 degrees)."""
    u, w = approach_frame(azimuth, elevation, roll)
    np.testing.assert_allclose(u, approach_direction(angle), atol=1e-12)
    np.testing.assert_allclose(w, lone_finger_direction(angle), atol=1e-12)


def test_roll_turns_the_finger_about_the_approach():
    """A roll of 90 degrees keeps the approach and turns the lone finger a right angle about it."""
    u0, w0 = approach_frame(30.0, 20.0, 0.0)
    u1, w1 = approach_frame(30.0, 20.0, 90.0)
    np.testing.assert_allclose(u0, u1, atol=1e-12)
    assert abs(w0 @ w1) < 1e-12 and abs(u1 @ w1) < 1e-12
    np.testing.assert_allclose(np.cross(w0, w1), u0, atol=1e-12)


@pytest.mark.parametrize("text", ["approach:1:2:3", "approach:a:0:0:0.01", "approach:0:95:0:0.01",
                                  "approach:0:0:0:-0.01", "approach:0:0:nan:0.01"])
def test_bad_approach_text_names_the_start(text):
    """A malformed approach start is an InputError on the field start that shows the accepted form."""
    with pytest.raises(InputError) as info:
        parse_approach_start(text)
    assert info.value.field == "start" and "approach:AZIMUTH_DEG" in str(info.value)


def test_random_approaches_are_reproducible_and_spread():
    """The same seed gives the same texts; the sides cover both hemispheres."""
    a, b = random_approaches(40, 7, 0.01), random_approaches(40, 7, 0.01)
    assert a == b and a != random_approaches(40, 8, 0.01)
    elevations = [parse_approach_start(t)[1] for t in a]
    assert min(elevations) < -20 and max(elevations) > 20


@pytest.mark.parametrize("approach, circle", [("approach:180:0:0:0.01", "circle:0:0.01"),
                                              ("approach:0:90:0:0.01", "circle:90:0.01")])
def test_approach_start_is_the_circle_start(grasp_cache, approach, circle):
    """An approach start in the x-z plane places the gripper where its circle start does (base
    reference and q)."""
    cases = [prepare_case(GraspCase(start=s, cloud_res=COARSE, sdf_res=COARSE), cache_dir=grasp_cache)
             for s in (approach, circle)]
    references = [np.eye(3) if c.setup.scene.base_reference_R_W is None else c.setup.scene.base_reference_R_W
                  for c in cases]
    np.testing.assert_allclose(references[0], references[1], atol=1e-9)
    np.testing.assert_allclose(cases[0].q_start, cases[1].q_start, atol=1e-6)
