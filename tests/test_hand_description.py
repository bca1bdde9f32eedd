"""The hand description schema (docs/hand.md): what a valid file gives, and how a bad one is refused.

Every refusal is one InputError naming the file and the field at fault and what is accepted.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from sipcc_drake.errors import InputError
from sipcc_drake.models import models_dir
from sipcc_drake.models.hand_description import (
    FIELDS,
    SCHEMA,
    HandDescription,
    hand_description_from_dict,
    load_hand_description,
)

GOOD = {"palm": {"link": "palm", "origin": [0, 0, 0.13], "approach": [0, 0, 2], "closing": [1, 0, 0]}}


def _error(tmp_path, data) -> str:
    path = tmp_path / "hand.json"
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    with pytest.raises(InputError) as info:
        load_hand_description(path)
    return str(info.value)


def test_the_gripper_example_reads_as_its_sidecar_says():
    """models/hands/gripper.json gives the sidecar's palm (face 0.13 m up +z, lone finger +x), postures."""
    hand = load_hand_description(models_dir() / "hands" / "gripper.json")
    sidecar = json.loads((models_dir() / "gripper" / "gripper.grasp.json").read_text())
    assert hand.palm.frame == "palm"
    np.testing.assert_allclose(hand.palm.origin, [0, 0, sidecar["palm_face_offset"]], atol=1e-12)
    np.testing.assert_allclose(hand.palm.approach, sidecar["palm_normal_B"], atol=1e-12)
    np.testing.assert_allclose(hand.palm.closing, sidecar["palm_closing_B"], atol=1e-12)
    assert hand.pre_grasp_posture == sidecar["joints_close"]
    assert hand.open_posture == sidecar["joints_far"]
    assert list(hand.palm_half_extents) == sidecar["palm_half_extents"]


def test_directions_are_normalised_and_a_frame_form_takes_its_axes():
    """approach [0, 0, 2] reads as a unit vector; {"frame": F} means F's +z approaches and +x closes."""
    hand = hand_description_from_dict(GOOD, "test")
    np.testing.assert_allclose(hand.palm.approach, [0, 0, 1], atol=1e-12)
    frame = hand_description_from_dict({"palm": {"frame": "panda_hand_tcp"}}, "test")
    assert frame.palm.frame == "panda_hand_tcp"
    np.testing.assert_allclose(frame.palm.origin, [0, 0, 0], atol=0)
    np.testing.assert_allclose(frame.palm.approach, [0, 0, 1], atol=0)
    np.testing.assert_allclose(frame.palm.closing, [1, 0, 0], atol=0)


def test_to_json_reads_back_to_the_same_description():
    """A description written by to_json (what inference prints) loads back unchanged."""
    data = {**GOOD, "name": "h", "opening": 0.08, "root_link": "hand", "collision_link_names": ["a", "b"],
            "clear_link_names": ["c"], "self_collision_ignore": {"a": ["b"]},
            "pre_grasp_posture": {"j": 0.1}, "open_posture": {"j": 0.0}, "standoff": 0.02}
    hand = hand_description_from_dict(data, "test")
    again = hand_description_from_dict(json.loads(json.dumps(hand.to_json())), "test")
    assert again == hand
    assert hand.ignored_pairs() == {frozenset(("a", "b"))}
    assert hand.to_json()["schema"] == SCHEMA


@pytest.mark.parametrize("data, words", [
    ("[1, 2]", ["expected a JSON object", "palm"]),
    ("{nope", ["not valid JSON"]),
    ({"palm": {"frame": "x"}, "palms": 1}, ["unknown fields", "palms", "accepted"]),
    ({}, ["'palm'", "is missing"]),
    ({"palm": {"frame": "x", "link": "y"}}, ["'palm'", "exactly one"]),
    ({"palm": {"link": "palm", "origin": [0, 0, 0], "approach": [0, 0, 1]}}, ["'palm.closing'", "missing"]),
    ({"palm": {"link": "palm", "origin": [0, 0], "approach": [0, 0, 1], "closing": [1, 0, 0]}},
     ["'palm.origin'", "3 numbers"]),
    ({"palm": {"link": "palm", "origin": [0, 0, 0], "approach": [0, 0, 0], "closing": [1, 0, 0]}},
     ["'palm.approach'", "non-zero"]),
    ({"palm": {"link": "palm", "origin": [0, 0, 0], "approach": [0, 0, 1], "closing": [0, 0.3, 1]}},
     ["'palm.closing'", "perpendicular"]),
    ({"palm": {"frame": "x", "origin": [0, 0, 0]}}, ["'palm.origin'", "link"]),
    ({"palm": {"frame": ""}}, ["'palm.frame'", "non-empty string"]),
    ({**GOOD, "opening": -1}, ["'opening'", "> 0"]),
    ({**GOOD, "palm_half_extents": [0.1]}, ["'palm_half_extents'", "2 numbers"]),
    ({**GOOD, "collision_link_names": "a"}, ["'collision_link_names'", "list of link names"]),
    ({**GOOD, "collision_link_names": []}, ["'collision_link_names'", "empty"]),
    ({**GOOD, "collision_link_names": ["a"], "clear_link_names": ["a"]}, ["'clear_link_names'", "either"]),
    ({**GOOD, "self_collision_ignore": [["a", "b"]]}, ["'self_collision_ignore'", "cuRobo"]),
    ({**GOOD, "pre_grasp_posture": {"j": "open"}}, ["'pre_grasp_posture.j'", "finite number"]),
    ({**GOOD, "open_posture": [0.1]}, ["'open_posture'", "joint name"]),
    ({**GOOD, "schema": "sipcc-hand/9"}, ["'schema'", SCHEMA]),
])
def test_a_bad_file_is_refused_naming_the_field(tmp_path, data, words):
    """Each malformed file gives one InputError naming the file, the field and what is accepted."""
    message = _error(tmp_path, data)
    assert "hand.json" in message
    for word in words:
        assert word in message, message


def test_the_schema_lists_every_field_the_dataclass_reads():
    """FIELDS (what a file may hold) covers every HandDescription field but the source path."""
    names = set(HandDescription.__dataclass_fields__) - {"source"}
    assert names <= set(FIELDS)
