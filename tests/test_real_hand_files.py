"""The five hand descriptions of models/hands/ for example-robot-data's hands, on the package's URDFs.

Each file must validate against the robot as the package installed it (its own URDF path, no
edit), and its close and far starts must build: within the joint limits, the palm facing the
object at least `standoff` off it (further when the fingers needed backing off), the far start
turned away from the close one. One end-to-end solve of a real hand (Allegro on
the wine glass) must converge and pass tests/grasp_checker.py. Coarse geometry keeps it fast.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from example_robots import HANDS, hand_urdf, requires_example_robot_data
from grasp_checker import check_grasp_result

from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.case_start import resolve_start
from sipcc_drake.grasp.hand_palm import fingertip_bodies, infer_hand_description
from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts
from sipcc_drake.models import build_scene, models_dir, resolve_object, resolve_robot
from sipcc_drake.models.hand_description import load_hand_description
from sipcc_drake.models.hand_subtree import cut_to_subtree

HAND_FILES = {hand: models_dir() / "hands" / f"{hand}.json" for hand in HANDS}
COARSE = {"cloud_res": 4e-3, "sdf_res": 4e-3}


def palm_in_world(setup, palm, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p_WP, approach_W): the palm face's centre and approach direction in world at q."""
    plant = setup.scene.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    X_WB = setup.scene.base_body.body_frame().CalcPoseInWorld(context)
    return X_WB.multiply(palm.face_B()), X_WB.rotation().multiply(palm.normal_B)


def test_every_example_robot_data_hand_has_a_file():
    """models/hands/ holds a description for each of the five hands, and each names its robot's hand."""
    for hand, path in HAND_FILES.items():
        data = json.loads(path.read_text())
        assert data["name"] == hand and "sipcc-grasp --robot" in data["comment"]
        assert load_hand_description(path).name == hand


@requires_example_robot_data
@pytest.mark.parametrize("hand", sorted(HANDS))
def test_hand_file_validates_and_its_starts_build(hand):
    """Against the package's own URDF the file validates and both starts face the object, far beyond close."""
    urdf = hand_urdf(hand)
    before = urdf.read_bytes()
    inputs = prepare_case(GraspCase(robot=str(urdf), object="sphere", start="close",
                                    hand=str(HAND_FILES[hand]), **COARSE))
    assert urdf.read_bytes() == before  # used as the package installed it
    setup, palm = inputs.setup, inputs.palm
    q_far = resolve_start("far", setup, palm, inputs.robot_defaults)
    points = setup.cloud_W.points
    centre = points.mean(axis=0)
    gaps, approaches = [], []
    for q in (inputs.q_start, q_far):
        assert np.all(np.isfinite(q))
        lower, upper = setup.scene.plant.GetPositionLowerLimits(), setup.scene.plant.GetPositionUpperLimits()
        assert np.all(q >= lower - 1e-9) and np.all(q <= upper + 1e-9)
        p_WP, approach_W = palm_in_world(setup, palm, q)
        toward = (centre - p_WP) / np.linalg.norm(centre - p_WP)
        assert approach_W @ toward > 0.9  # the palm faces the object
        gaps.append(float(np.min(np.linalg.norm(points - p_WP, axis=1))))
        approaches.append(approach_W)
    assert min(gaps) >= 0.01 - 1e-3  # at least the 0.01 m standoff (more where the fingers backed off)
    turned = np.degrees(np.arccos(np.clip(approaches[0] @ approaches[1], -1.0, 1.0)))
    assert turned > 10.0  # the far start turns 20 degrees about the vertical


@requires_example_robot_data
def test_allegro_holds_the_wine_glass_and_the_checker_agrees(tmp_path):
    """Allegro (own URDF, models/hands/allegro.json) converges on the wine glass; the checker passes."""
    inputs = prepare_case(GraspCase(robot=str(hand_urdf("allegro")), object="wineglass", start="close",
                                    hand=str(HAND_FILES["allegro"]), cloud_res=2e-3, sdf_res=2e-3))
    result = solve_grasp_with_restarts(inputs.setup, inputs.q_start, restart=RestartSettings(seed=0),
                                       settings=inputs.solver_settings(max_iters=60))
    assert result.converged, result.message if hasattr(result, "message") else result.status
    data = result.to_json()
    data["settings"]["case"] = inputs.describe()
    path = tmp_path / "allegro_wineglass.json"
    path.write_text(json.dumps(data))
    report = check_grasp_result(path)
    assert report.passed, report.summary()


@requires_example_robot_data
def test_psyonic_inference_takes_the_finger_links_above_the_anchors():
    """Cut out of Alex's URDF, the Psyonic hand's fingertips are the five *_L2 links (the *_anchor
    leaves below them carry no geometry) and the inferred approach points along the straight
    fingers (+z of the base link); models/hands/psyonic.json instead approaches along the palm's
    normal (+y, where the fingers curl: docs/hand.md, "Choosing the palm"), across the fingers."""
    robot = cut_to_subtree(resolve_robot(hand_urdf("psyonic")), "RightPsyonicAbilityBaseLink")
    scene = build_scene(robot, resolve_object("sphere"))
    assert sorted(b.name() for b in fingertip_bodies(scene)) == sorted(
        f"Right_{finger}_L2" for finger in ("index", "middle", "ring", "pinky", "thumb"))
    inferred = np.asarray(infer_hand_description(scene).palm.approach)
    written = np.asarray(load_hand_description(HAND_FILES["psyonic"]).palm.approach)
    assert inferred @ np.array([0.0, 0.0, 1.0]) > 0.9
    assert abs(inferred @ written) < 0.35
