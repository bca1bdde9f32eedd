"""The MuJoCo hold engine on tiny hand-built scenes with known answers, and on one real result.

Scenes: a free box (falls as g t^2 / 2), a sphere in a fixed V cradle (stays; rolls away when
pushed along the groove), a cube pinched by two PD-held pads on prismatic joints
(holds with twice the friction it needs, slips with half), and the feed-forward's sign.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo engine needs pip mujoco (extra 'physics')")

from sipcc_drake.physics.mujoco_engine import feed_forward_torques, run_hold  # noqa: E402
from sipcc_drake.physics.mujoco_model import build_hold_model  # noqa: E402
from sipcc_drake.physics.mujoco_settings import MujocoSettings  # noqa: E402
from sipcc_drake.physics.scene import HoldContact, HoldRobot, HoldScene, make_object  # noqa: E402
from sipcc_drake.physics.settings import HoldSettings  # noqa: E402

G = 9.8
CONTRACT_KEYS = {"engine", "feed_forward", "settle", "pushes", "wall_time_s", "notes"}
SETTLE_KEYS = {"passed", "translation_m", "rotation_deg", "drift_translation_m", "drift_rotation_deg",
               "duration_s"}
PUSH_KEYS = {"direction", "force_N", "passed", "translation_m", "rotation_deg"}


def _write_box_obj(path: Path, extents) -> Path:
    import trimesh

    trimesh.creation.box(extents=extents).export(path)
    return path


def _write_sphere_obj(path: Path, radius: float) -> Path:
    import trimesh

    trimesh.creation.icosphere(subdivisions=3, radius=radius).export(path)
    return path


def _inertial(mass: float = 0.05) -> str:
    return (f'<inertial><mass value="{mass}"/>'
            '<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>')


def _box_collision(xyz, rpy, size) -> str:
    return (f'<collision><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
            f'<geometry><box size="{size[0]} {size[1]} {size[2]}"/></geometry></collision>')


def _check_contract(out: dict, push: bool) -> None:
    assert CONTRACT_KEYS <= set(out)
    assert out["engine"] == "mujoco"
    assert SETTLE_KEYS <= set(out["settle"])
    assert len(out["pushes"]) == (6 if push else 0)
    for entry in out["pushes"]:
        assert PUSH_KEYS <= set(entry)
    assert [p["direction"] for p in out["pushes"]] == (["+x", "-x", "+y", "-y", "+z", "-z"] if push else [])
    json.dumps(out)  # plain JSON types only


def test_free_object_falls_as_half_g_t_squared(tmp_path):
    """A free box with no robot falls 0.5 g t^2 in 0.3 s, without turning."""
    box = make_object("box", _write_box_obj(tmp_path / "box.obj", (0.04, 0.04, 0.04)), np.eye(4), 0.2)
    scene = HoldScene(object=box, robot=None, gravity_W=np.array([0.0, 0.0, -G]), friction=0.5)
    settings = HoldSettings(settle_duration_s=0.3, drift_window_s=0.1)
    out = run_hold(scene, settings, feed_forward=False, push=False,
                   mujoco_settings=MujocoSettings(lost_factor=None), cache_dir=tmp_path)
    _check_contract(out, push=False)
    t = out["settle"]["duration_s"]
    assert t == pytest.approx(0.3)
    # semi-implicit Euler: 0.5 g dt^2 n (n + 1), 1/n = 0.3 % above 0.5 g t^2
    np.testing.assert_allclose(out["settle"]["translation_m"], 0.5 * G * t * t, rtol=5e-3)
    drift = 0.5 * G * (t * t - (t - 0.1) ** 2)
    np.testing.assert_allclose(out["settle"]["drift_translation_m"], drift, rtol=1e-2)
    assert out["settle"]["rotation_deg"] < 1e-6
    assert not out["settle"]["passed"]


def _cradle_scene(tmp_path: Path, friction: float, radius: float = 0.03, angle: float = math.radians(30)):
    """A sphere resting in a fixed V groove along x (two plates inclined +-angle), just touching both."""
    centre = np.array([0.0, 0.0, 0.1])
    collisions = []
    for sign in (1.0, -1.0):
        normal = np.array([0.0, -sign * math.sin(angle), math.cos(angle)])  # plate's upward normal
        plate_centre = centre - radius * normal - 0.005 * normal  # plate 1 cm thick
        collisions.append(_box_collision(plate_centre, (sign * angle, 0.0, 0.0), (0.12, 0.06, 0.01)))
    urdf = tmp_path / "cradle.urdf"
    urdf.write_text(f'<robot name="cradle"><link name="cradle">{_inertial(1.0)}{"".join(collisions)}</link>'
                    '</robot>')
    X_WO = np.eye(4)
    X_WO[:3, 3] = centre
    sphere = make_object("ball", _write_sphere_obj(tmp_path / "ball.obj", radius), X_WO, 0.3)
    robot = HoldRobot(urdf=urdf, X_WBase=np.eye(4), joint_positions={})
    return HoldScene(object=sphere, robot=robot, gravity_W=np.array([0.0, 0.0, -G]), friction=friction)


def test_sphere_in_fixed_cradle_stays_and_carries_its_weight(tmp_path):
    """A sphere in a V groove settles by a fraction of a millimetre; the contacts carry m g upward.

    Pushed down or across the groove it stays, pushed along the groove it rolls away (nothing resists).
    """
    scene = _cradle_scene(tmp_path, friction=0.8)
    out = run_hold(scene, HoldSettings(), feed_forward=False, push=True, cache_dir=tmp_path)
    _check_contract(out, push=True)
    assert out["settle"]["passed"], out["settle"]
    assert out["settle"]["translation_m"] < 2e-4
    assert out["settle"]["drift_translation_m"] < 1e-4  # a faceted ball creeps along the groove: ~1e-5
    np.testing.assert_allclose(out["mujoco"]["net_contact_force_W"], [0.0, 0.0, 0.3 * G], atol=1e-3)
    pushes = {p["direction"]: p for p in out["pushes"]}
    assert pushes["-z"]["passed"]  # (a faceted ball rocks a few mm from facet to facet: not < 1 mm)
    assert pushes["+y"]["passed"]  # 0.5 m g across the groove: the 30-degree plate holds it
    assert not pushes["+x"]["passed"] and pushes["+x"]["translation_m"] > 0.02


def _vee_block_scene(tmp_path: Path, friction: float, half: float = 0.02):
    """A cube turned 45 degrees about x resting on two plates at +-45 degrees (a 90-degree V along x)."""
    angle = math.radians(45)
    collisions = []
    for sign in (1.0, -1.0):
        normal = np.array([0.0, -sign * math.sin(angle), math.cos(angle)])
        plate_centre = np.array([0.0, 0.0, 0.1]) - half * normal - 0.005 * normal
        collisions.append(_box_collision(plate_centre, (sign * angle, 0.0, 0.0), (0.12, 0.08, 0.01)))
    urdf = tmp_path / "vee.urdf"
    urdf.write_text(f'<robot name="vee"><link name="vee">{_inertial(1.0)}{"".join(collisions)}</link>'
                    '</robot>')
    X_WO = np.eye(4)
    X_WO[:3, :3] = [[1, 0, 0], [0, math.cos(angle), -math.sin(angle)], [0, math.sin(angle), math.cos(angle)]]
    X_WO[:3, 3] = [0.0, 0.0, 0.1]
    cube = make_object("cube", _write_box_obj(tmp_path / "vcube.obj", (2 * half,) * 3), X_WO, 0.2)
    robot = HoldRobot(urdf=urdf, X_WBase=np.eye(4), joint_positions={})
    return HoldScene(object=cube, robot=robot, gravity_W=np.array([0.0, 0.0, -G]), friction=friction)


@pytest.mark.parametrize("friction, holds", [(0.8, True), (0.2, False)])
def test_cube_in_vee_resists_a_push_along_the_groove_by_friction(tmp_path, friction, holds):
    """A cube in a 90-degree V holds a push along the groove by friction only when mu is large enough.

    It carries m g / cos 45 of normal force, so friction resists up to mu * 1.41 m g: 0.5 m g is held
    with mu = 0.8 (1.13 m g) and not with 0.2 (0.28 m g).
    """
    out = run_hold(_vee_block_scene(tmp_path, friction), HoldSettings(), feed_forward=False, push=True,
                   cache_dir=tmp_path)
    assert out["settle"]["passed"], out["settle"]
    assert out["settle"]["translation_m"] < 2e-4
    push_x = out["pushes"][0]
    assert push_x["direction"] == "+x"
    assert push_x["passed"] == holds, push_x
    if not holds:
        assert push_x["translation_m"] > 0.1  # 0.5 m g - 0.28 m g accelerates it ~2 m/s^2 for 1 s


def _pinch_scene(tmp_path: Path, friction: float, squeeze_N: float = 5.0, mass: float = 0.2,
                 half: float = 0.02):
    """A cube (half-size `half`) between two pads on prismatic joints along x, pads touching its faces.

    The result's forces: each pad presses squeeze_N inward and carries half the weight upward.
    Friction needed: (m g / 2) / squeeze_N.
    """
    pad = (0.01, 0.03, 0.03)
    links = [f'<link name="base">{_inertial(1.0)}</link>']
    joints = []
    for name, sign in (("left", -1.0), ("right", 1.0)):
        links.append(f'<link name="{name}_pad">{_inertial(0.05)}'
                     f'{_box_collision((sign * (half + pad[0] / 2), 0, 0), (0, 0, 0), pad)}</link>')
        joints.append(f'<joint name="{name}_slide" type="prismatic"><parent link="base"/>'
                      f'<child link="{name}_pad"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>'
                      '<limit lower="-0.05" upper="0.05" effort="100" velocity="1"/></joint>')
    urdf = tmp_path / "pinch.urdf"
    urdf.write_text(f'<robot name="pinch">{"".join(links)}{"".join(joints)}</robot>')
    cube = make_object("cube", _write_box_obj(tmp_path / "cube.obj", (2 * half,) * 3), np.eye(4), mass)
    lift = mass * G / 2
    contacts = (
        HoldContact("left_pad", np.array([-half, 0.0, 0.0]), np.array([squeeze_N, 0.0, lift])),
        HoldContact("right_pad", np.array([half, 0.0, 0.0]), np.array([-squeeze_N, 0.0, lift])),
    )
    robot = HoldRobot(urdf=urdf, X_WBase=np.eye(4), joint_positions={"left_slide": 0.0, "right_slide": 0.0},
                      contacts=contacts)
    return HoldScene(object=cube, robot=robot, gravity_W=np.array([0.0, 0.0, -G]), friction=friction)


def _needed_friction(mass: float = 0.2, squeeze_N: float = 5.0) -> float:
    return mass * G / 2 / squeeze_N


def test_feed_forward_pushes_the_pads_onto_the_object(tmp_path):
    """The feed-forward J^T f, f the force ON the object, pushes each pad toward the cube.

    The left pad's slide (+x axis) gets +5 N, the right one -5 N; the object's own dofs get nothing.
    """
    scene = _pinch_scene(tmp_path, friction=1.0)
    hold = build_hold_model(scene, HoldSettings(), MujocoSettings(), cache_dir=tmp_path)
    data = mujoco.MjData(hold.model)
    data.qpos[:] = hold.qpos_start
    mujoco.mj_forward(hold.model, data)
    tau = feed_forward_torques(hold, data, scene.robot.contacts)
    dof = {mujoco.mj_id2name(hold.model, mujoco.mjtObj.mjOBJ_JOINT, hold.model.dof_jntid[i]): i
           for i in hold.robot_dofs}
    np.testing.assert_allclose(tau[dof["left_slide"]], 5.0, atol=1e-12)
    np.testing.assert_allclose(tau[dof["right_slide"]], -5.0, atol=1e-12)
    np.testing.assert_allclose(tau[hold.object_dofs:hold.object_dofs + 6], 0.0)


def test_feed_forward_of_a_revolute_joint_is_the_moment_of_the_force(tmp_path):
    """A force f on the object at lever r from a hinge about z gives tau = (r x f)_z."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(
        f'<robot name="arm"><link name="base">{_inertial(1.0)}</link>'
        f'<link name="arm">{_inertial(0.1)}{_box_collision((0.05, 0, 0), (0, 0, 0), (0.1, 0.01, 0.01))}'
        '</link>'
        '<joint name="hinge" type="revolute"><parent link="base"/><child link="arm"/>'
        '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-3" upper="3" effort="10" velocity="1"/></joint></robot>')
    X_WO = np.eye(4)
    X_WO[:3, 3] = [0.3, 0.0, 0.0]  # far from the arm: no contact matters here
    obj = make_object("box", _write_box_obj(tmp_path / "box.obj", (0.02, 0.02, 0.02)), X_WO, 0.1)
    X_WBase = np.eye(4)
    X_WBase[:3, 3] = [0.0, 0.0, 0.5]
    contact = HoldContact("arm", np.array([0.08, 0.0, 0.5]), np.array([0.0, 2.0, 0.0]))
    robot = HoldRobot(urdf=urdf, X_WBase=X_WBase, joint_positions={"hinge": 0.0}, contacts=(contact,))
    scene = HoldScene(object=obj, robot=robot)
    hold = build_hold_model(scene, HoldSettings(), MujocoSettings(), cache_dir=tmp_path)
    data = mujoco.MjData(hold.model)
    data.qpos[:] = hold.qpos_start
    mujoco.mj_forward(hold.model, data)
    tau = feed_forward_torques(hold, data, robot.contacts)
    np.testing.assert_allclose(tau[hold.robot_dofs], [0.08 * 2.0], atol=1e-12)


def test_pinched_cube_holds_above_its_friction_margin(tmp_path):
    """With twice the friction it needs and the feed-forward squeeze, the cube holds: settle and pushes."""
    scene = _pinch_scene(tmp_path, friction=2.0 * _needed_friction())
    out = run_hold(scene, HoldSettings(), feed_forward=True, push=True, cache_dir=tmp_path)
    _check_contract(out, push=True)
    assert out["settle"]["passed"], out["settle"]
    assert out["settle"]["translation_m"] < 1e-3
    # the pads press with about the squeeze asked (less what the PD's spring takes back)
    normal = out["mujoco"]["normal_force_by_link_N"]
    assert 3.0 < normal["left_pad"] < 5.5 and 3.0 < normal["right_pad"] < 5.5, normal
    np.testing.assert_allclose(out["mujoco"]["net_contact_force_W"], [0.0, 0.0, 0.2 * G], atol=2e-2)


def test_pinched_cube_slips_below_its_friction_margin(tmp_path):
    """With half the friction it needs, the squeezed cube slides out of the pads."""
    scene = _pinch_scene(tmp_path, friction=0.5 * _needed_friction())
    out = run_hold(scene, HoldSettings(), feed_forward=True, push=False, cache_dir=tmp_path)
    assert not out["settle"]["passed"]
    assert out["settle"]["translation_m"] > 5e-3


def test_pinched_cube_falls_without_the_feed_forward(tmp_path):
    """The control run: pads held at q just touching the cube, no squeeze: it falls out."""
    scene = _pinch_scene(tmp_path, friction=2.0 * _needed_friction())
    out = run_hold(scene, HoldSettings(), feed_forward=False, push=False, cache_dir=tmp_path)
    assert not out["feed_forward"]
    assert not out["settle"]["passed"]


@pytest.mark.parametrize("pieces", ["coacd", "prisms"])
def test_non_convex_object_rests_on_a_plate_in_either_piece_model(tmp_path, pieces):
    """An L-shaped prism lying on a fixed plate stays, as CoACD pieces or as surface prisms."""
    if pieces == "coacd":
        pytest.importorskip("coacd", reason="CoACD (pip coacd, extra 'physics') splits non-convex meshes")
    from test_mujoco_coacd_pieces import _l_prism

    urdf = tmp_path / "plate.urdf"
    urdf.write_text(f'<robot name="plate"><link name="plate">{_inertial(1.0)}'
                    f'{_box_collision((0.02, 0.02, -0.005), (0, 0, 0), (0.1, 0.1, 0.01))}</link></robot>')
    ell = make_object("ell", _l_prism(tmp_path / "ell.obj"), np.eye(4), 0.1)
    scene = HoldScene(object=ell, robot=HoldRobot(urdf=urdf, X_WBase=np.eye(4), joint_positions={}),
                      gravity_W=np.array([0.0, 0.0, -G]), friction=0.5)
    out = run_hold(scene, HoldSettings(settle_duration_s=0.5, drift_window_s=0.2), feed_forward=False,
                   push=False, mujoco_settings=MujocoSettings(object_pieces=pieces), cache_dir=tmp_path)
    assert out["settle"]["passed"] and out["settle"]["translation_m"] < 2e-4, out["settle"]
    np.testing.assert_allclose(out["mujoco"]["net_contact_force_W"], [0.0, 0.0, 0.1 * G], atol=1e-3)
    assert any(("CoACD pieces" if pieces == "coacd" else "surface prisms") in n for n in out["notes"])
