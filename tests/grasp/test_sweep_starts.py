"""Circle starts of the Table II sweep and the floating base's reference frame (issue 16).

Coarse geometry (3 mm cloud and SDFs) on the sphere; the gaps are checked against SceneGraph's
exact signed distance from the sphere's centre to the links' convex collision meshes.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from tolerances import VALUE_ATOL

from apps import sipcc_grasp
from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.grasp.case import GraspCase, prepare_case
from sipcc_drake.grasp.case_start import parse_circle_start, resolve_start
from sipcc_drake.grasp.solve import solve_grasp
from sipcc_drake.grasp.starts import configuration_from
from sipcc_drake.grasp.sweep_starts import (
    PREGRASP_FIELD,
    SWEEP_ANGLES_DEG,
    SWEEP_GAPS_M,
    StartGap,
    approach_direction,
    circle_joints,
    circle_start,
    lone_finger_direction,
)
from sipcc_drake.models import build_scene, resolve_object, resolve_robot
from sipcc_drake.models.base_reference import base_pose_in_world, rebase
from sipcc_drake.viz.result_json import scene_from_result_json

COARSE = 3e-3
SPHERE_RADIUS = 0.063
#: How far the sphere's 5,120-face mesh and the 3 mm cloud may put the solver's gap from the
#: exact distance to the ideal sphere, m.
GAP_TOLERANCE = 1e-3


def _case(grasp_cache, start: str, obj: str = "sphere"):
    return prepare_case(GraspCase(object=obj, start=start, cloud_res=COARSE, sdf_res=COARSE),
                        cache_dir=grasp_cache)


def _exact_gap(scene, q: np.ndarray, centre_W: np.ndarray) -> float:
    """Least exact distance, m, from the sphere's surface to any robot collision geometry at q."""
    context = scene.diagram.CreateDefaultContext()
    scene.plant.SetPositions(scene.plant.GetMyContextFromRoot(context), q)
    query = scene.scene_graph.get_query_output_port().Eval(scene.scene_graph.GetMyContextFromRoot(context))
    distances = query.ComputeSignedDistanceToPoint(np.asarray(centre_W, dtype=float))
    return min(d.distance for d in distances) - SPHERE_RADIUS


def _pose(scene, q: np.ndarray, body: str = "palm") -> RigidTransform:
    context = scene.plant.CreateDefaultContext()
    scene.plant.SetPositions(context, q)
    return scene.plant.EvalBodyPoseInWorld(context, scene.plant.GetBodyByName(body))


@pytest.fixture(scope="module")
def sweep(grasp_cache):
    """{(angle, gap): (PreparedCase of the angle, q)} for the whole sweep, 24 angles x 4 gaps."""
    starts = {}
    for angle in SWEEP_ANGLES_DEG:
        prepared = _case(grasp_cache, f"circle:{angle}:{SWEEP_GAPS_M[0]}")
        starts[angle, SWEEP_GAPS_M[0]] = (prepared, prepared.q_start)
        for gap in SWEEP_GAPS_M[1:]:
            starts[angle, gap] = (prepared, circle_start(prepared.setup, prepared.palm, angle, gap))
    return starts


def test_every_sweep_start_is_within_the_joint_limits(sweep):
    """All 96 starts, 90 and 270 deg (palm facing straight down and up) included, lie in the limits."""
    assert len(sweep) == 96
    for (angle, gap), (prepared, q) in sweep.items():
        lower, upper = prepared.setup.scene.joint_limits()
        assert np.all(q >= lower) and np.all(q <= upper), (angle, gap)


def test_circle_starts_have_base_angles_near_zero(sweep):
    """Measured about its own orientation, every circle start's base roll, pitch and yaw are ~0."""
    for (angle, gap), (_, q) in sweep.items():
        np.testing.assert_allclose(q[:3], 0.0, atol=1e-9, err_msg=f"{angle} deg, {gap} m")


def test_the_nearest_link_is_at_the_requested_gap(sweep):
    """The cloud's exact gap is the target (to 0.02 mm); the ideal sphere's within 1 mm of it, and at
    5 mm (inside the SDF grids) so is the solver's own least link distance."""
    gaps = {}
    for (angle, gap), (prepared, q) in sweep.items():
        measure = gaps.setdefault(angle, StartGap(prepared.setup))
        assert measure(q) == pytest.approx(gap, abs=2e-5), (angle, gap)
        exact = _exact_gap(prepared.setup.scene, q, prepared.setup.com_W)
        assert exact == pytest.approx(gap, abs=GAP_TOLERANCE), (angle, gap, exact)
        if gap <= 0.005:
            solver_gap = float(np.min(prepared.setup.distance.deepest_points(q)[1]))
            assert solver_gap == pytest.approx(gap, abs=GAP_TOLERANCE), (angle, gap)


def test_the_palm_faces_the_centre_along_the_approach(sweep):
    """The palm normal is u(a) and the palm face centre lies on the line through the centre along it."""
    for (angle, gap), (prepared, q) in sweep.items():
        X_WB = _pose(prepared.setup.scene, q)
        normal_W = X_WB.rotation().multiply(prepared.palm.normal_B)
        np.testing.assert_allclose(normal_W, approach_direction(angle), atol=1e-9)
        face_W = X_WB.multiply(prepared.palm.face_offset * prepared.palm.normal_B)
        to_centre = prepared.setup.com_W - face_W
        assert to_centre @ normal_W > SPHERE_RADIUS  # in front of the palm, beyond the surface
        assert np.linalg.norm(np.cross(to_centre, normal_W)) < 1e-9, (angle, gap)


def test_the_lone_finger_is_on_top_at_0_and_underneath_at_180(sweep):
    """Finger a (the lone one) stands above the paired fingers b and c at 0 deg and below them at 180,
    and the palm's closing axis points along w(a)."""
    for angle, above in ((0, True), (180, False), (45, True), (135, False), (315, True), (225, False)):
        prepared, q = sweep[angle, SWEEP_GAPS_M[0]]
        scene = prepared.setup.scene
        z = {name: _pose(scene, q, name).translation()[2]
             for name in ("a_proximal", "b_proximal", "c_proximal")}
        height = z["a_proximal"] - 0.5 * (z["b_proximal"] + z["c_proximal"])
        assert (height > 0) == above and abs(height) > 0.05, (angle, height)
        closing_W = _pose(scene, q).rotation().multiply(prepared.palm.closing_B)
        np.testing.assert_allclose(closing_W, lone_finger_direction(angle), atol=1e-9)


def test_angle_0_is_the_close_start_turned_and_open(grasp_cache, coarse_sphere):
    """circle:0 has the close start's orientation and the sidecar's pre-grasp joints, and keeps the
    world base (no reference); the close start keeps its own joints."""
    prepared = _case(grasp_cache, "circle:0:0.005")
    close = coarse_sphere[0]
    assert prepared.setup.scene.base_reference_R_W is None
    np.testing.assert_allclose(prepared.q_start[:3], close.q_start[:3], atol=1e-12)
    names = prepared.setup.scene.q_names()
    pregrasp = circle_joints(prepared.robot_defaults, prepared.palm)
    assert pregrasp == prepared.robot_defaults[PREGRASP_FIELD] and pregrasp != prepared.palm.joints["close"]
    for name, value in pregrasp.items():
        assert prepared.q_start[names.index(name)] == pytest.approx(value, abs=VALUE_ATOL), name
        assert close.q_start[names.index(name)] == prepared.palm.joints["close"].get(name, 0.0)
    assert close.setup.scene.base_reference_R_W is None  # the built-in starts are unchanged


def test_the_pregrasp_puts_the_sphere_between_the_fingers(sweep):
    """From above (90 deg) at the 5 mm gap, the palm stands 0.06 to 0.12 m from the sphere's centre
    (the paper's Fig. 4 range) and some distal link's closest point lies below the equator: normal
    forces there can lift the sphere, which no point of the upper half can."""
    prepared, q = sweep[90, SWEEP_GAPS_M[0]]
    setup = prepared.setup
    X_WB = _pose(setup.scene, q)
    face_W = X_WB.multiply(prepared.palm.face_offset * prepared.palm.normal_B)
    assert 0.06 <= np.linalg.norm(setup.com_W - face_W) <= 0.12
    points, _ = setup.distance.deepest_points(q)
    heights = {name: float(setup.cloud_W.points[p][2] - setup.com_W[2])
               for name, p in zip(setup.link_names, points)}
    assert min(h for name, h in heights.items() if "distal" in name) < 0.0, heights


def test_circle_joints_reads_the_sidecar_field(coarse_sphere):
    """Without joints_pregrasp the circle starts take the close joints; a malformed field names it."""
    palm = coarse_sphere[0].palm
    assert circle_joints({}, palm) == palm.joints["close"]
    assert circle_joints({PREGRASP_FIELD: {"a_medial_joint": 1}}, palm) == {"a_medial_joint": 1.0}
    for bad in ([0.1], {"a_medial_joint": "x"}, {"a_medial_joint": float("nan")}, {"a_medial_joint": True}):
        with pytest.raises(ModelError, match=PREGRASP_FIELD):
            circle_joints({PREGRASP_FIELD: bad}, palm, "sidecar.json")


def test_base_reference_round_trip(grasp_cache):
    """q -> world pose -> q: a pose set about a reference is the plant's, and rebasing keeps it in world."""
    robot, obj = resolve_robot("gripper"), resolve_object("sphere", cache_dir=grasp_cache)
    R_WP = RotationMatrix(RollPitchYaw(0.3, 1.4, -0.7)).matrix()
    turned = build_scene(robot, obj, base_reference_R_W=R_WP, cache_dir=grasp_cache)
    plain = build_scene(robot, obj, cache_dir=grasp_cache)
    assert turned.q_names() == plain.q_names()
    X_WB = RigidTransform(RollPitchYaw(0.2, -1.5707963, 0.4), [0.1, -0.2, 0.3])  # palm straight down
    joints = {"a_medial_joint": 0.3}
    q = configuration_from(turned, X_WB, joints)
    assert np.allclose(_pose(turned, q).GetAsMatrix4(), X_WB.GetAsMatrix4(), atol=1e-12)
    R_WF, p_WF = base_pose_in_world(q[:6], R_WP)
    X_WF = _pose(turned, q).multiply(RigidTransform(RollPitchYaw(robot.base_frame_rpy), np.zeros(3)))
    np.testing.assert_allclose(R_WF, X_WF.rotation().matrix(), atol=1e-12)
    np.testing.assert_allclose(p_WF, X_WF.translation(), atol=1e-12)
    q_plain = q.copy()
    q_plain[:6] = rebase(q[:6], R_WP, None)
    assert np.allclose(_pose(plain, q_plain).GetAsMatrix4(), X_WB.GetAsMatrix4(), atol=1e-12)
    back = rebase(q_plain[:6], None, R_WP)
    np.testing.assert_allclose(back, q[:6], atol=1e-12)


def test_a_steep_inline_start_is_measured_about_its_own_orientation(grasp_cache, coarse_sphere):
    """A start given with base pitch 90 deg (refused before) is accepted, at the same world pose."""
    q_world = coarse_sphere[0].q_start.copy()
    q_world[:6] = [0.1, np.pi / 2, 0.2, 0.0, 0.0, 0.4]
    prepared = _case(grasp_cache, ",".join(repr(float(v)) for v in q_world))
    assert prepared.setup.scene.base_reference_R_W is not None
    np.testing.assert_allclose(prepared.q_start[:3], 0.0, atol=1e-9)
    expected = _pose(coarse_sphere[0].setup.scene, q_world)
    assert np.allclose(_pose(prepared.setup.scene, prepared.q_start).GetAsMatrix4(),
                       expected.GetAsMatrix4(), atol=1e-9)


def test_a_short_solve_from_circle_90_and_its_json(grasp_cache, coarse_sphere, tmp_path):
    """Two outer iterations from circle:90:0.005 run; the JSON records the reference and the world pose,
    and a start from it continues exactly (same reference) or is converted (another scene)."""
    prepared = _case(grasp_cache, "circle:90:0.005")
    settings = prepared.solver_settings(max_iters=2)
    result = solve_grasp(prepared.setup, prepared.q_start, oracle="LSO", settings=settings)
    data = result.to_json()
    R_WP = np.asarray(data["base_reference_R_W"])
    np.testing.assert_allclose(R_WP, prepared.setup.scene.base_reference_R_W, atol=0)
    X_WB = _pose(prepared.setup.scene, result.q)
    np.testing.assert_allclose(data["base"]["position"], X_WB.translation(), atol=1e-12)
    path = tmp_path / "circle90.json"
    path.write_text(json.dumps(data))
    again = _case(grasp_cache, str(path))
    np.testing.assert_allclose(again.setup.scene.base_reference_R_W, R_WP, rtol=0, atol=VALUE_ATOL)
    np.testing.assert_allclose(again.q_start, result.q, rtol=0, atol=VALUE_ATOL)
    plain = coarse_sphere[0]  # a scene without a reference: the file's base is converted
    q = resolve_start(str(path), plain.setup, plain.palm, plain.robot_defaults)
    assert np.allclose(_pose(plain.setup.scene, q).GetAsMatrix4(), X_WB.GetAsMatrix4(), atol=1e-9)
    viewer_scene = scene_from_result_json(data)  # sipcc-view rebuilds the scene with the reference
    link = data["links"][0]
    X_WL = _pose(viewer_scene, np.asarray(data["q_vector"]), link["name"])
    np.testing.assert_allclose(X_WL.GetAsMatrix4(), link["X_WL"], atol=1e-12)  # meshes in link frames


@pytest.mark.parametrize("text", ["circle:abc:0.005", "circle:90", "circle:90:0.005:1", "circle:90:-0.01",
                                  "circle:90:1", "circle:nan:0.005", "circle:90:inf", "CIRCLE::"])
def test_malformed_circle_starts_are_refused(text):
    """A circle start that is not two finite numbers with a gap in [0, 0.3] m names the accepted form."""
    with pytest.raises(InputError, match="circle:ANGLE_DEG:GAP_M") as info:
        parse_circle_start(text)
    assert info.value.field == "start"


def test_circle_start_parses():
    """circle:ANGLE:GAP gives (angle deg, gap m); other starts are not circle starts."""
    assert parse_circle_start(" circle:-15:0.025 ") == (-15.0, 0.025)
    assert parse_circle_start("close") is None
    assert parse_circle_start("results/circle.json") is None


def test_a_malformed_circle_start_on_the_command_line(grasp_cache, monkeypatch, capsys):
    """sipcc-grasp --start circle:90 exits 2 with one line naming --start and the accepted form."""
    monkeypatch.setenv("SIPCC_DRAKE_CACHE", str(grasp_cache))
    code = sipcc_grasp.main(["--start", "circle:90", "--cloud-res", "3e-3", "--sdf-res", "3e-3"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "--start 'circle:90' is not circle:ANGLE_DEG:GAP_M" in err[0]


def test_a_start_file_with_a_bad_reference_is_refused(grasp_cache, coarse_sphere, tmp_path):
    """A start file whose base_reference_R_W is not a rotation is refused, naming the file and field."""
    data = {"q_names": coarse_sphere[0].setup.scene.q_names(), "q_vector": list(coarse_sphere[0].q_start),
            "base_reference_R_W": [[1, 0, 0], [0, 2, 0], [0, 0, 1]]}
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match="base_reference_R_W must be a 3x3 rotation"):
        _case(grasp_cache, str(path))
