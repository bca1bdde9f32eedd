"""Hand descriptions applied to a robot: palm, inference, auto start candidates, postures, self-collision.

Coarse (3 mm) geometry; no solve.
"""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest
from tolerances import VALUE_ATOL

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.grasp.auto_starts import candidate_directions, rank_candidates
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.hand_palm import fingertip_bodies, infer_hand_description, palm_spec
from sipcc_drake.grasp.starts import joint_posture
from sipcc_drake.models import build_scene, models_dir, resolve_object, resolve_robot
from sipcc_drake.models.hand_description import hand_description_from_dict, load_hand_description
from sipcc_drake.models.hand_subtree import cut_to_subtree
from sipcc_drake.models.self_collision import touching_pairs

COARSE = 3e-3
GRIPPER_HAND = str(models_dir() / "hands" / "gripper.json")



def _urdf_link(name: str, mesh: str | None = None) -> str:
    """A URDF link of 0.1 kg, with one of the gripper's collision meshes (or none)."""
    inertial = ('<inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" '
                'iyz="0"/></inertial>')
    path = models_dir() / "gripper" / "meshes" / mesh if mesh else None
    geometry = f'<collision><geometry><mesh filename="{path}"/></geometry></collision>' if mesh else ""
    return f'<link name="{name}">{inertial}{geometry}</link>'

def _case(cache, **kw):
    return prepare_case(GraspCase(cloud_res=COARSE, sdf_res=COARSE, **kw), cache_dir=cache)


def _body_poses(setup, q) -> dict[str, np.ndarray]:
    """Every robot body's pose in world (4x4) at q."""
    plant = setup.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return {plant.get_body(b).name(): plant.EvalBodyPoseInWorld(context, plant.get_body(b)).GetAsMatrix4()
            for b in plant.GetBodyIndices(setup.scene.robot_instance)}


@pytest.fixture(scope="module")
def gripper_scene():
    """The gripper without its sidecar's base frame (as a hand description uses it), beside the sphere."""
    robot = dataclasses.replace(resolve_robot("gripper"), base_frame_rpy=(0.0, 0.0, 0.0))
    return build_scene(robot, resolve_object("sphere"))


@pytest.mark.parametrize("start", ["close", "far"])
def test_the_gripper_hand_file_gives_the_sidecars_start(grasp_cache, start):
    """models/hands/gripper.json and the gripper's grasp sidecar put every link at the same pose in world."""
    by_sidecar = _case(grasp_cache, object="wineglass", start=start)
    by_hand = _case(grasp_cache, object="wineglass", start=start, hand=GRIPPER_HAND)
    a, b = _body_poses(by_sidecar.setup, by_sidecar.q_start), _body_poses(by_hand.setup, by_hand.q_start)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_allclose(b[name], a[name], atol=1e-9, err_msg=name)
    # the hand's base angles are measured about the start's own orientation: no RPY singularity
    np.testing.assert_allclose(by_hand.q_start[:3], 0.0, atol=1e-9)


def test_auto_on_the_sphere_is_the_close_start(grasp_cache):
    """No candidate fits a 126 mm sphere in the gripper's opening, so auto's first is exactly close."""
    close = _case(grasp_cache, object="sphere", start="close")
    auto = _case(grasp_cache, object="sphere", start="auto")
    assert not any(c.fits for c in auto.candidates)
    assert auto.candidates[0].label == "side+x/closing+z"
    np.testing.assert_allclose(auto.q_start, close.q_start, rtol=0.0, atol=VALUE_ATOL)


def test_auto_on_the_box_closes_across_its_thin_side(grasp_cache):
    """For the box (60 x 160 x 210 mm) the candidates closing across its 60 mm come first, from a side."""
    auto = _case(grasp_cache, object="box", start="auto")
    first = auto.candidates[0]
    assert first.fits and first.label == "side+y/closing-x"
    np.testing.assert_allclose(first.extent, 0.06, atol=2e-3)
    assert [c.fits for c in auto.candidates] == sorted((c.fits for c in auto.candidates), reverse=True)
    # the palm faces +y: its normal in world is the approach direction
    R_WB = auto.setup.plant.EvalBodyPoseInWorld(
        _context(auto.setup, auto.q_start), auto.setup.scene.base_body).rotation().matrix()
    np.testing.assert_allclose(R_WB @ auto.palm.normal_B, [0, 1, 0], atol=1e-9)
    np.testing.assert_allclose(R_WB @ auto.palm.closing_B, [-1, 0, 0], atol=1e-9)
    # the next candidates are what the restarts take, each a valid start of its own setup
    setup, q, label = auto.next_start(2)
    assert label == auto.candidates[2].label == "above/closing+x"
    R_WB = setup.plant.EvalBodyPoseInWorld(_context(setup, q), setup.scene.base_body).rotation().matrix()
    np.testing.assert_allclose(R_WB @ auto.palm.normal_B, [0, 0, -1], atol=1e-9)
    assert np.min(setup.distance.deepest_points(q)[1]) > 0  # clear of the box
    assert setup.hand_report is auto.setup.hand_report  # its result reports the same candidates
    assert auto.next_start(len(auto.candidates)) is None


def _context(setup, q):
    context = setup.plant.CreateDefaultContext()
    setup.plant.SetPositions(context, q)
    return context


def test_ranking_puts_fitting_candidates_first_in_the_listed_order():
    """A flat slab 40 mm thick along z fits only candidates that close along z; opening unknown: none fit."""
    rng = np.random.default_rng(0)
    points = rng.uniform([-0.1, -0.1, -0.02], [0.1, 0.1, 0.02], size=(2000, 3))
    ranked = rank_candidates(points, opening=0.05)
    fitting = [c.label for c in ranked if c.fits]
    assert fitting == ["side+x/closing+z", "side+y/closing+z", "side-x/closing+z", "side-y/closing+z"]
    assert len(ranked) == len(candidate_directions()) == 12
    assert not any(c.fits for c in rank_candidates(points, opening=None))


def test_among_fitting_candidates_the_narrow_grips_come_first():
    """A box 0.06 x 0.16 x 0.21 m in a hand opening 0.31 m fits every candidate: the grips across
    its 0.06 m width come first (listed order among them), then the wider ones; a cube keeps the
    listed order, as its extents differ only by sampling."""
    rng = np.random.default_rng(0)
    box = rng.uniform([-0.03, -0.08, -0.105], [0.03, 0.08, 0.105], size=(4000, 3))
    ranked = rank_candidates(box, opening=0.31)
    assert all(c.fits for c in ranked)
    assert [c.label for c in ranked[:4]] == ["side+y/closing-x", "side-y/closing+x", "above/closing+x",
                                             "below/closing+x"]
    extents = [c.extent for c in ranked]
    assert max(extents[:4]) < 0.061 and min(extents[4:]) > 0.15
    cube = rng.uniform(-0.05, 0.05, size=(4000, 3))
    assert [c.label for c in rank_candidates(cube, opening=0.31)] == [
        label for label, _, _ in candidate_directions()]


def test_a_lateral_grip_ranks_by_the_extent_across_approach_and_closing():
    """Gripping along approach x closing (a parallel gripper whose closing axis lies across its
    fingers), the 40 mm slab fits the side candidates whose closing axis is horizontal."""
    rng = np.random.default_rng(0)
    points = rng.uniform([-0.1, -0.1, -0.02], [0.1, 0.1, 0.02], size=(2000, 3))
    fitting = [c.label for c in rank_candidates(points, opening=0.05, grip=(0.0, 1.0)) if c.fits]
    assert fitting == ["side+x/closing+y", "side+y/closing-x", "side-x/closing-y", "side-y/closing+x"]


def test_postures_are_clipped_into_limits_and_mimic_consistent(gripper_scene):
    """A posture beyond a joint's limit is clipped, and the scissor joint c follows b as its mimic says."""
    scene = gripper_scene
    names = scene.q_names()
    q = joint_posture(scene, scene.default_q(), {"a_medial_joint": 3.0, "scissor_b": 0.2, "scissor_c": 0.9})
    lower, upper = scene.joint_limits()
    medial = names.index("a_medial_joint")
    assert q[medial] == pytest.approx(upper[medial], abs=VALUE_ATOL)
    assert q[names.index("scissor_c")] == pytest.approx(-0.2, abs=1e-12)
    with pytest.raises(ModelError, match="no_such_joint.*its joints"):
        joint_posture(scene, scene.default_q(), {"no_such_joint": 0.0})


def test_a_hand_naming_what_the_robot_lacks_is_refused_before_any_geometry(grasp_cache, tmp_path):
    """Unknown palm frames and posture joints are InputErrors naming the field, raised on the bare scene."""
    for data, words in [
        ({"palm": {"frame": "wrist"}}, ["'palm'", "wrist", "a_distal"]),
        ({"palm": {"frame": "palm"}, "pre_grasp_posture": {"thumb": 0.1}}, ["'pre_grasp_posture'", "thumb"]),
        ({"palm": {"frame": "palm"}, "collision_link_names": ["glove"]}, ["'collision_link_names'", "glove"]),
    ]:
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(data))
        with pytest.raises(InputError) as info:
            _case(tmp_path / "empty_cache", object="sphere", hand=str(path))
        for word in words:
            assert word in str(info.value), str(info.value)
    assert not any((tmp_path / "empty_cache").glob("sdf_*")), "an SDF was built before the check"


def test_inference_finds_the_grippers_palm(gripper_scene):
    """From its tree alone: palm on the root, approach out of the palm (+z), closing toward finger a."""
    hand = infer_hand_description(gripper_scene)
    assert hand.palm.frame == "palm"
    np.testing.assert_allclose(hand.palm.approach, [0, 0, 1], atol=1e-2)  # the palm mesh is off-centre by mm
    np.testing.assert_allclose(hand.palm.closing, [1, 0, 0], atol=1e-6)
    assert 0.12 < hand.palm.origin[2] < 0.15  # the palm face, 0.13 m up
    assert 0.05 < hand.opening < 0.12
    # what is printed reads back as a valid description
    again = hand_description_from_dict(json.loads(json.dumps(hand.to_json())), "inferred")
    assert palm_spec(again, gripper_scene).opening == pytest.approx(hand.opening, abs=1e-3)


def test_a_robot_without_sidecar_gets_an_inferred_hand(grasp_cache, tmp_path):
    """The gripper's URDF copied away from its sidecar: the case infers a hand and auto still starts clear."""
    src = models_dir() / "gripper"
    shutil.copy(src / "gripper.urdf", tmp_path / "hand.urdf")
    (tmp_path / "meshes").symlink_to(src / "meshes")
    prepared = _case(grasp_cache, robot=str(tmp_path / "hand.urdf"), object="box")
    assert prepared.hand_inferred and prepared.hand is not None
    assert prepared.setup.hand_report["inferred"] is True
    assert np.min(prepared.setup.distance.deepest_points(prepared.q_start)[1]) > 0


def _two_finger_urdf(tmp_path, overlap: bool) -> str:
    """A palm with two fingers on revolute joints whose knuckle meshes overlap at rest (or not)."""
    meshes = models_dir() / "gripper" / "meshes"
    y = 0.0 if overlap else 0.08

    def link(name, mesh):
        return (f'<link name="{name}"><inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" '
                f'ixy="0" ixz="0" iyz="0"/></inertial><collision><geometry><mesh filename="{meshes / mesh}"/>'
                f'</geometry></collision></link>')

    def joint(name, child, y):
        return (f'<joint name="{name}" type="revolute"><parent link="palm"/><child link="{child}"/>'
                f'<origin xyz="0 {y} 0.2"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" '
                f'velocity="1"/></joint>')

    text = (f'<robot name="two">{link("palm", "palm_collision.obj")}{link("f1", "knuckle_collision.obj")}'
            f'{link("f2", "knuckle_collision.obj")}{joint("j1", "f1", 0.0)}{joint("j2", "f2", y)}</robot>')
    path = tmp_path / f"two_{overlap}.urdf"
    path.write_text(text)
    return str(path)


def test_pairs_touching_at_rest_are_ignored_and_listed(grasp_cache, tmp_path):
    """Two fingers overlapping at rest are filtered from self-collision and listed; apart, nothing is."""
    hand = tmp_path / "two.json"
    hand.write_text(json.dumps({"palm": {"link": "palm", "origin": [0, 0, 0.13], "approach": [0, 0, 1],
                                         "closing": [1, 0, 0]}}))
    overlapping = _case(grasp_cache, robot=_two_finger_urdf(tmp_path, True), object="sphere",
                        hand=str(hand), start="close")
    assert overlapping.setup.self_collision_ignored == [("f1", "f2")]
    apart = _case(grasp_cache, robot=_two_finger_urdf(tmp_path, False), object="sphere", hand=str(hand),
                  start="close")
    assert apart.setup.self_collision_ignored == []
    assert touching_pairs(apart.setup.scene, [apart.setup.scene.default_q()]) == []
    inspector = overlapping.setup.scene.scene_graph.model_inspector()
    plant = overlapping.setup.plant
    g1 = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("f1"))[0]
    g2 = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("f2"))[0]
    assert inspector.CollisionFiltered(g1, g2)


def test_the_gripper_and_humanoid_have_no_pair_touching_at_rest(gripper_scene):
    """Auto-ignore changes nothing for our own robots (their Table I runs keep their MPCCs)."""
    assert touching_pairs(gripper_scene, [gripper_scene.default_q()]) == []
    humanoid = build_scene(resolve_robot("humanoid"), resolve_object("big_sphere"))
    assert touching_pairs(humanoid, [humanoid.default_q()]) == []


def test_root_link_cuts_the_hand_out_of_a_whole_robot(tmp_path):
    """The humanoid cut at l_wrist keeps the wrist and the 15 finger links below it, and floats."""
    cut = cut_to_subtree(resolve_robot("humanoid"), "l_wrist", tmp_path)
    scene = build_scene(cut, resolve_object("big_sphere"))
    names = {scene.plant.get_body(b).name() for b in scene.plant.GetBodyIndices(scene.robot_instance)}
    assert scene.base_body.name() == "l_wrist"
    assert "torso" not in names and "r_palm" not in names and "l_index_distal" in names
    assert scene.plant.num_positions() == 6 + 16
    with pytest.raises(InputError, match="root_link 'l_wirst' is not a link"):
        cut_to_subtree(resolve_robot("humanoid"), "l_wirst", tmp_path)


def test_hand_description_file_loads_for_the_cli_example():
    """The example file is what docs/hand.md shows for the gripper."""
    hand = load_hand_description(GRIPPER_HAND)
    assert hand.name == "gripper" and hand.opening == pytest.approx(0.073)


def test_a_hand_at_the_end_of_an_arm_is_found_for_inference(tmp_path):
    """The fingertips' common ancestor is the hand's root: an arm with a two-finger hand is cut there."""
    from sipcc_drake.models.hand_subtree import hand_root_link

    link = _urdf_link

    def joint(name, parent, child):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                '<axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')

    arm = (f'<robot name="arm">{link("base", "palm_collision.obj")}{link("upper")}'
           f'{link("hand", "palm_collision.obj")}{link("f1", "distal_collision.obj")}'
           f'{link("f2", "distal_collision.obj")}'
           f'{joint("j0", "base", "upper")}{joint("j1", "upper", "hand")}{joint("j2", "hand", "f1")}'
           f'{joint("j3", "hand", "f2")}</robot>')
    path = tmp_path / "arm.urdf"
    path.write_text(arm)
    assert hand_root_link(path) == "hand"
    assert hand_root_link(models_dir() / "gripper" / "gripper.urdf") is None  # the robot is the hand
    assert hand_root_link(models_dir() / "humanoid" / "humanoid.urdf") is None  # limbs end everywhere


def _parallel_gripper(tmp_path):
    """A scene of a palm with two prismatic fingers 0.2 m out along its z, closing along y
    (j2 mimics j1; both closed at their defaults, open at 0.04), beside the sphere."""
    link = _urdf_link

    def finger(name, child, axis, mimic=""):
        return (f'<joint name="{name}" type="prismatic"><parent link="palm"/><child link="{child}"/>'
                f'<origin xyz="0 0 0.2"/><axis xyz="{axis}"/><limit lower="0" upper="0.04" effort="1" '
                f'velocity="1"/>{mimic}</joint>')

    path = tmp_path / "parallel.urdf"
    mimic = '<mimic joint="j1"/>'
    path.write_text(f'<robot name="parallel">{link("palm", "palm_collision.obj")}'
                    f'{link("left", "distal_collision.obj")}{link("right", "distal_collision.obj")}'
                    f'{finger("j1", "left", "0 1 0")}{finger("j2", "right", "0 -1 0", mimic)}</robot>')
    return build_scene(resolve_robot(path), resolve_object("sphere"))


def test_inference_opens_a_parallel_gripper_and_keeps_its_mimic(tmp_path):
    """Two prismatic fingers closed at their defaults: the inferred postures open them to their limit,
    the mimic finger with them, and the opening is their spread."""
    scene = _parallel_gripper(tmp_path)
    hand = infer_hand_description(scene)
    assert hand.open_posture["j1"] == pytest.approx(0.04, abs=1e-9)
    q = joint_posture(scene, scene.default_q(), hand.pre_grasp_posture)
    names = scene.q_names()
    assert q[names.index("j2")] == pytest.approx(0.04, abs=1e-9)
    np.testing.assert_allclose(np.abs(hand.palm.closing), [0, 1, 0], atol=1e-6)
    assert hand.opening == pytest.approx(0.08, abs=2e-3)


def test_a_closing_axis_across_a_parallel_grippers_fingers_grips_along_the_lateral_axis(tmp_path):
    """A description whose closing axis lies across the two fingers (as the Panda hand's
    panda_hand_tcp +x): the grip axis is the lateral one, along which the open fingers spread
    80 mm; with the closing axis along the fingers' line the grip axis is the closing axis."""
    scene = _parallel_gripper(tmp_path)
    opened = {"j1": 0.04, "j2": 0.04}
    for closing, grip in (([1, 0, 0], (0.0, 1.0)), ([0, 1, 0], (1.0, 0.0))):
        hand = hand_description_from_dict({
            "palm": {"link": "palm", "origin": [0, 0, 0.15], "approach": [0, 0, 1], "closing": closing},
            "pre_grasp_posture": opened, "open_posture": opened}, "test")
        palm = palm_spec(hand, scene)
        np.testing.assert_allclose(np.abs(palm.grip_in_palm()), grip, atol=1e-9)
        assert palm.opening == pytest.approx(0.08, abs=2e-3)


def test_a_hand_with_an_opposed_finger_grips_along_its_closing_axis(gripper_scene):
    """Our gripper's file: its two side-by-side fingers spread across the closing axis too, yet
    the lone finger opposes them along it, so the grip axis stays the closing axis."""
    palm = palm_spec(load_hand_description(GRIPPER_HAND), gripper_scene)
    np.testing.assert_allclose(palm.grip_in_palm(), (1.0, 0.0), atol=1e-9)


def test_fingertips_are_the_deepest_links_with_geometry_below_bare_anchor_leaves(tmp_path):
    """Fingers ending in geometry-less anchor links (as Psyonic's *_anchor): the finger links above
    the anchors are the fingertips, and the inferred approach points from the palm toward them."""
    link = _urdf_link

    def joint(name, parent, child, xyz, kind="revolute"):
        limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>' if kind == "revolute" else ""
        return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="{xyz}"/><axis xyz="0 1 0"/>{limit}</joint>')

    path = tmp_path / "anchored.urdf"
    path.write_text(
        f'<robot name="anchored">{link("palm", "palm_collision.obj")}'
        f'{link("left", "distal_collision.obj")}{link("right", "distal_collision.obj")}'
        f'{link("left_anchor")}{link("right_anchor")}'
        f'{joint("jl", "palm", "left", "0 0.04 0.2")}{joint("jr", "palm", "right", "0 -0.04 0.2")}'
        f'{joint("al", "left", "left_anchor", "0 0 0.04", "fixed")}'
        f'{joint("ar", "right", "right_anchor", "0 0 0.04", "fixed")}</robot>')
    scene = build_scene(resolve_robot(path), resolve_object("sphere"))
    assert sorted(b.name() for b in fingertip_bodies(scene)) == ["left", "right"]
    hand = infer_hand_description(scene)
    np.testing.assert_allclose(hand.palm.approach, [0, 0, 1], atol=1e-2)  # the palm mesh is off-centre by mm
    np.testing.assert_allclose(np.abs(hand.palm.closing), [0, 1, 0], atol=1e-6)
