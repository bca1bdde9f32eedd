"""Tests of the models (gripper, objects) and their loader sipcc_drake.models."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.geometry import Role
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from sipcc_drake.errors import InputError, MeshError, ModelError
from sipcc_drake.models import (
    OBJECTS,
    ROBOTS,
    build_scene,
    models_dir,
    resolve_object,
    resolve_robot,
)

GRIPPER_Q_NAMES = [
    "base_roll", "base_pitch", "base_yaw", "base_x", "base_y", "base_z",
    "a_proximal_joint", "a_medial_joint", "a_distal_joint",
    "scissor_b", "b_proximal_joint", "b_medial_joint", "b_distal_joint",
    "scissor_c", "c_proximal_joint", "c_medial_joint", "c_distal_joint",
]
# REFERENCE_FACTS.md joint ranges, degrees.
FACT_LIMITS_DEG = {"scissor": (-17, 17), "proximal": (-35, 35), "medial": (0, 90), "distal": (-25, 73)}
MM = 1e-3


@pytest.fixture(scope="module")
def gripper_scene():
    return build_scene(resolve_robot("gripper"), resolve_object("wineglass"), RigidTransform([0.0, 0.0, 0.3]))


def _palm_poses(scene, q):
    """Pose of every robot body in the palm frame for positions q (base at identity)."""
    plant = scene.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    X_WP = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("palm"))
    return {plant.get_body(b).name(): X_WP.inverse() @ plant.EvalBodyPoseInWorld(context, plant.get_body(b))
            for b in plant.GetBodyIndices(scene.robot_instance)}


def _q(scene, **values):
    q = scene.default_q()
    names = scene.q_names()
    for name, value in values.items():
        q[names.index(name)] = value
    return q


def test_builtins_resolve():
    """Every registered robot and object name resolves to existing files."""
    for name in ROBOTS:
        robot = resolve_robot(name)
        assert robot.description_path.is_file() and robot.floating_base
    for name in OBJECTS:
        obj = resolve_object(name)
        assert obj.name == name and obj.mesh_path.is_file() and obj.description_path.is_file()
        assert obj.friction == pytest.approx(0.7)


def test_gripper_structure(gripper_scene):
    """The gripper has 13 links, 12 moving joints plus the thumb weld, and 17 q entries in a fixed order."""
    plant = gripper_scene.plant
    bodies = plant.GetBodyIndices(gripper_scene.robot_instance)
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(gripper_scene.robot_instance)]
    assert len(bodies) == 13
    assert sorted(j.type_name() for j in joints).count("revolute") == 11
    assert sum(j.type_name() == "weld" for j in joints) == 1
    assert plant.num_positions() == 17
    assert gripper_scene.q_names() == GRIPPER_Q_NAMES
    assert gripper_scene.base_body.name() == "palm"
    assert len(gripper_scene.contact_links) == 13
    for link in gripper_scene.contact_links:
        assert link.mesh_path.is_file()
        assert link.X_BG.IsExactlyIdentity()


def test_gripper_joint_limits_match_facts(gripper_scene):
    """Joint limits are the facts' degree ranges in radians; the base pitch stays off +/-90 degrees."""
    lower, upper = gripper_scene.joint_limits()
    for name, lo, hi in zip(gripper_scene.q_names()[6:], lower[6:], upper[6:]):
        kind = "scissor" if name.startswith("scissor") else name.split("_")[1]
        expect = FACT_LIMITS_DEG[kind]
        assert (lo, hi) == pytest.approx((math.radians(expect[0]), math.radians(expect[1])), abs=1e-9)
    assert np.all(np.isinf(lower[3:6])) and np.all(np.isinf(upper[3:6]))
    assert upper[1] == pytest.approx(math.pi / 2 - 0.05) and lower[1] == pytest.approx(-(math.pi / 2 - 0.05))
    assert upper[0] == pytest.approx(2 * math.pi) and upper[2] == pytest.approx(2 * math.pi)
    q0 = gripper_scene.default_q()
    assert np.all(q0 >= lower) and np.all(q0 <= upper)


def test_gripper_couplings(caplog):
    """The scissor coupling is exposed as data; Drake parses it silently into one coupler constraint."""
    robot = resolve_robot("gripper")
    (coupling,) = robot.couplings
    assert (coupling.joint, coupling.mimicked_joint) == ("scissor_c", "scissor_b")
    assert (coupling.multiplier, coupling.offset) == pytest.approx((-1.0, 0.0), abs=1e-12)
    plant = MultibodyPlant(0.0)
    with caplog.at_level(logging.WARNING, logger="drake"):
        Parser(plant).AddModels(str(robot.description_path))
        plant.Finalize()
    assert plant.num_constraints() == 1
    assert not [r for r in caplog.records if r.name.startswith("drake")]


def test_gripper_finger_layout(gripper_scene):
    """Finger bases sit on the palm face 0.074 m apart (b, c) and 0.091 m across from the thumb (a)."""
    X = _palm_poses(gripper_scene, gripper_scene.default_q())
    a, b, c = (X[f"{f}_knuckle"].translation() for f in "abc")
    for p in (a, b, c):
        assert p[2] == pytest.approx(0.130, abs=1e-9)
    assert np.linalg.norm(b - c) == pytest.approx(0.074, abs=1e-9)
    assert a[0] - b[0] == pytest.approx(0.091, abs=1e-9) and a[0] - c[0] == pytest.approx(0.091, abs=1e-9)
    for f in "abc":
        proximal, medial, distal = (X[f"{f}_{k}"].translation() for k in ("proximal", "medial", "distal"))
        assert np.linalg.norm(medial - proximal) == pytest.approx(0.05715, abs=1e-9)
        assert np.linalg.norm(distal - medial) == pytest.approx(0.03894, abs=1e-9)


def test_gripper_flexion_and_scissor_directions(gripper_scene):
    """Positive flexion curls each finger toward the opposite side; positive scissor_b turns b toward +y."""
    straight = _palm_poses(gripper_scene, gripper_scene.default_q())
    curled = _palm_poses(gripper_scene, _q(gripper_scene, a_proximal_joint=0.5, b_proximal_joint=0.5,
                                           c_proximal_joint=0.5))
    for f, sign in (("a", -1.0), ("b", 1.0), ("c", 1.0)):
        dx = curled[f"{f}_distal"].translation()[0] - straight[f"{f}_distal"].translation()[0]
        assert sign * dx > 0.02
    spread = _palm_poses(gripper_scene, _q(gripper_scene, scissor_b=0.2, scissor_c=-0.2, b_proximal_joint=0.5,
                                           c_proximal_joint=0.5))
    assert spread["b_distal"].translation()[1] > curled["b_distal"].translation()[1] + 0.005
    assert spread["c_distal"].translation()[1] < curled["c_distal"].translation()[1] - 0.005


def test_gripper_meshes_closed_convex_and_sized():
    """Every gripper link mesh is closed, outward-wound and small; collision meshes are convex;
    sizes match."""
    mesh_dir = models_dir() / "gripper" / "meshes"
    paths = sorted(mesh_dir.glob("*.obj"))
    assert len(paths) == 10
    for path in paths:
        mesh = trimesh.load(path, force="mesh")
        assert mesh.is_watertight and mesh.is_winding_consistent, path
        assert mesh.volume > 0, path
        assert len(mesh.faces) <= 3000, path
        if "collision" in path.name:
            assert mesh.is_convex, path
    palm = trimesh.load(mesh_dir / "palm_collision.obj")
    assert palm.bounds[0] == pytest.approx([-0.0665, -0.0525, 0.0], abs=0.5 * MM)
    assert palm.bounds[1] == pytest.approx([0.0665, 0.0525, 0.130], abs=0.5 * MM)
    for kind in ("proximal", "medial", "distal", "knuckle"):
        width = trimesh.load(mesh_dir / f"{kind}_collision.obj").extents[1]
        assert width == pytest.approx(0.031, abs=0.5 * MM)
    assert trimesh.load(mesh_dir / "distal_collision.obj").bounds[1][2] == pytest.approx(0.040, abs=0.5 * MM)


def test_gripper_not_self_colliding_when_open(gripper_scene):
    """At q = 0 no pair of gripper collision geometries is closer than 1 cm."""
    context = gripper_scene.diagram.CreateDefaultContext()
    query = gripper_scene.scene_graph.get_query_output_port().Eval(
        gripper_scene.scene_graph.GetMyContextFromRoot(context))
    distances = [r.distance for r in query.ComputeSignedDistancePairwiseClosestPoints()]
    assert distances and min(distances) > 0.01


@pytest.mark.parametrize("name, radius", [("sphere", 0.063), ("big_sphere", 0.15)])
def test_sphere_meshes(name, radius):
    """The spheres are closed, centred at the origin with the facts' radius and a 1 kg mass."""
    obj = resolve_object(name)
    mesh = trimesh.load(obj.mesh_path, force="mesh")
    assert mesh.is_watertight and mesh.volume > 0
    assert np.linalg.norm(mesh.vertices, axis=1) == pytest.approx(radius, abs=1e-6)
    assert obj.mass == pytest.approx(1.0, rel=1e-12) and np.allclose(obj.com_O, 0.0, atol=1e-9)


@pytest.mark.parametrize("name, width, height, mass",
                         [("wineglass", 0.18, 0.27, 0.1), ("bowl", 0.26, 0.16, 0.1)])
def test_revolved_object_meshes(name, width, height, mass):
    """Glass and bowl are closed, stand on z = 0 around the z axis, match the facts' size,
    and are open cups."""
    obj = resolve_object(name)
    mesh = trimesh.load(obj.mesh_path, force="mesh")
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert len(mesh.faces) <= 20000
    assert mesh.bounds[0][2] == pytest.approx(0.0, abs=1e-9)
    assert mesh.extents[0] == pytest.approx(width, abs=3 * MM)
    assert mesh.extents[1] == pytest.approx(width, abs=3 * MM)
    assert mesh.extents[2] == pytest.approx(height, abs=3 * MM)
    assert obj.mass == pytest.approx(mass, rel=1e-12)
    assert obj.com_O == pytest.approx(mesh.center_mass, abs=1e-6)
    assert abs(obj.com_O[0]) < 1e-9 and abs(obj.com_O[1]) < 1e-9
    # Thin-walled and open: the solid is a small part of its convex hull, and a point just
    # below the rim on the axis is outside the material.
    assert mesh.volume < 0.1 * mesh.convex_hull.volume
    assert not mesh.contains([[0.0, 0.0, height - 0.02]])[0]


def test_object_descriptions_agree_with_sidecars():
    """Each object's SDFormat inertial has the sidecar's mass and centre of mass."""
    plant = MultibodyPlant(0.0)
    for name in OBJECTS:
        obj = resolve_object(name)
        instance = Parser(plant).AddModels(str(obj.description_path))[0]
        body = plant.GetBodyByName(name, instance)
        assert body.default_mass() == pytest.approx(obj.mass)
        assert body.default_com() == pytest.approx(obj.com_O, abs=1e-8)


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_build_scene_with_each_object(name):
    """The gripper and each object build into one scene;
    the object is welded at X_WO, visual only by default."""
    X_WO = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.1, -0.2, 0.3])
    scene = build_scene(resolve_robot("gripper"), resolve_object(name), X_WO)
    plant = scene.plant
    context = plant.CreateDefaultContext()
    assert plant.EvalBodyPoseInWorld(context, scene.object_body).IsNearlyEqualTo(X_WO, 1e-12)
    assert plant.num_positions() == 17
    assert plant.gravity_field().gravity_vector() == pytest.approx([0.0, 0.0, -9.8])
    assert plant.GetCollisionGeometriesForBody(scene.object_body) == []
    inspector = scene.scene_graph.model_inspector()
    object_frame = plant.GetBodyFrameIdOrThrow(scene.object_body.index())
    assert len(inspector.GetGeometries(object_frame, Role.kIllustration)) == 1


def test_build_scene_object_collision_on_request():
    """With register_object_collision the object gets one collision geometry with its friction."""
    scene = build_scene(resolve_robot("gripper"), resolve_object("sphere", friction=0.5), RigidTransform(),
                        register_object_collision=True)
    geometries = scene.plant.GetCollisionGeometriesForBody(scene.object_body)
    assert len(geometries) == 1
    props = scene.scene_graph.model_inspector().GetProximityProperties(geometries[0])
    assert props.GetProperty("material", "coulomb_friction").static_friction() == pytest.approx(0.5)


def test_bare_stl_mesh_converted_with_defaults(tmp_path, monkeypatch):
    """A bare STL mesh becomes a cached OBJ; com defaults to its volume centroid, friction to 0.7."""
    monkeypatch.setenv("SIPCC_DRAKE_CACHE", str(tmp_path / "cache"))
    box = trimesh.creation.box(extents=[0.1, 0.2, 0.3])
    box.apply_translation([0.01, 0.02, 0.03])
    stl = tmp_path / "box.stl"
    box.export(stl)
    obj = resolve_object(stl, mass=2.0)
    assert obj.mesh_path.suffix == ".obj" and obj.mesh_path.is_file()
    assert str(obj.mesh_path).startswith(str(tmp_path / "cache"))
    assert obj.com_O == pytest.approx([0.01, 0.02, 0.03], abs=1e-6)  # STL stores float32
    assert obj.friction == pytest.approx(0.7, rel=1e-12) and obj.description_path is None
    override = resolve_object(stl, mass=2.0, com=[0, 0, 0], friction=0.3)
    assert override.com_O == pytest.approx([0, 0, 0]) and override.friction == pytest.approx(0.3, rel=1e-12)
    with pytest.raises(ValueError):
        obj.com_O[0] = 1.0  # read-only


def test_custom_sdf_description(tmp_path):
    """An SDFormat object description supplies its mesh, mass, com and friction."""
    trimesh.creation.icosphere(radius=0.05).export(tmp_path / "ball.obj")
    (tmp_path / "ball.sdf").write_text(
        '<sdf version="1.7"><model name="ball"><link name="ball"><inertial><pose>0 0 0.001 0 0 0</pose>'
        "<mass>0.3</mass></inertial><collision name='c'><geometry><mesh><uri>ball.obj</uri></mesh></geometry>"
        "<surface><friction><ode><mu>0.4</mu></ode></friction></surface></collision></link></model></sdf>")
    obj = resolve_object(tmp_path / "ball.sdf")
    assert obj.mass == pytest.approx(0.3, rel=1e-12) and obj.com_O == pytest.approx([0, 0, 0.001])
    assert obj.friction == pytest.approx(0.4, rel=1e-12)
    assert obj.mesh_path == (tmp_path / "ball.obj").resolve()


def test_robot_by_path():
    """A robot description given by path resolves with its couplings."""
    robot = resolve_robot(models_dir() / "gripper" / "gripper.urdf", floating_base=False)
    assert robot.name == "gripper" and not robot.floating_base and len(robot.couplings) == 1
    scene = build_scene(robot, resolve_object("sphere"), RigidTransform())
    assert scene.plant.num_positions() == 11


# --- errors ---------------------------------------------------------------------------------


def test_error_missing_files(tmp_path):
    """A missing robot, description or mesh file is an error naming the path."""
    with pytest.raises(ModelError, match="nope.urdf"):
        resolve_robot(tmp_path / "nope.urdf")
    with pytest.raises(ModelError, match="nope.sdf"):
        resolve_object(tmp_path / "nope.sdf")
    with pytest.raises(MeshError, match="nope.obj"):
        resolve_object(tmp_path / "nope.obj", mass=1.0)


def test_error_missing_models_dir(tmp_path, monkeypatch):
    """With $SIPCC_DRAKE_MODELS pointing elsewhere, built-ins are looked up there and reported missing."""
    monkeypatch.setenv("SIPCC_DRAKE_MODELS", str(tmp_path))
    with pytest.raises(ModelError, match=str(tmp_path)):
        resolve_robot("gripper")


def test_error_unknown_names():
    """An unknown model name is an error listing the valid names."""
    with pytest.raises(ModelError, match="gripper"):
        resolve_robot("robotiq")
    with pytest.raises(ModelError, match="big_sphere.*bowl.*sphere.*wineglass"):
        resolve_object("teapot")


def test_error_not_watertight(tmp_path):
    """An open mesh is refused as an object, naming the file and saying 'not watertight'."""
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)
    path = tmp_path / "open_box.obj"
    open_box.export(path)
    with pytest.raises(MeshError, match=r"open_box\.obj.*not watertight"):
        resolve_object(path, mass=1.0)


def test_error_inward_wound(tmp_path):
    """A closed mesh wound inward (negative volume) is refused."""
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    inverted = trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False)
    path = tmp_path / "inside_out.obj"
    inverted.export(path)
    with pytest.raises(MeshError, match="inside_out.obj"):
        resolve_object(path, mass=1.0)


def test_error_unsupported_format(tmp_path):
    """An unsupported suffix is an error naming it and the accepted ones."""
    with pytest.raises(ModelError, match=r"'\.dae'.*\.obj"):
        resolve_object(tmp_path / "thing.dae", mass=1.0)
    with pytest.raises(ModelError, match=r"'\.xml'.*\.urdf"):
        resolve_robot(tmp_path / "robot.xml")


@pytest.mark.parametrize("mass", [0.0, -1.0, float("nan"), "heavy"])
def test_error_bad_mass(mass):
    """A mass that is not a finite number > 0 kg is an InputError naming the field."""
    with pytest.raises(InputError, match="mass"):
        resolve_object("sphere", mass=mass)


def test_error_mass_required_for_bare_mesh():
    """A bare mesh without a mass is an InputError."""
    with pytest.raises(InputError, match="mass is required"):
        resolve_object(models_dir() / "objects" / "sphere.obj")


@pytest.mark.parametrize("friction", [-0.1, float("inf")])
def test_error_bad_friction(friction):
    """A friction coefficient below 0 (or not finite) is an InputError naming the field."""
    with pytest.raises(InputError, match="friction"):
        resolve_object("sphere", friction=friction)


@pytest.mark.parametrize("com", [[0.0, 0.0], [0.0, float("nan"), 0.0], "centre", [[0, 0, 0]]])
def test_error_bad_com(com):
    """A centre of mass that is not 3 finite numbers is an InputError naming the field."""
    with pytest.raises(InputError, match="com"):
        resolve_object("sphere", com=com)


def test_paths_are_absolute():
    """Resolved model paths are absolute, so they work from any working directory."""
    assert resolve_robot("gripper").description_path.is_absolute()
    assert Path(resolve_object("bowl").mesh_path).is_absolute()


def test_contact_links_are_the_plant_links_of_the_robot(gripper_scene):
    """The scene's contact links are collision_mesh_links of the robot's bodies, in that order."""
    from sipcc_drake.geometry.plant_links import collision_mesh_links

    plant = gripper_scene.plant
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(gripper_scene.robot_instance)]
    found = collision_mesh_links(plant, gripper_scene.scene_graph, bodies)
    assert [(link.body.index(), link.mesh_path) for link in found] == [
        (link.body.index(), link.mesh_path) for link in gripper_scene.contact_links
    ]
    assert all(link.X_BG.IsExactlyIdentity() for link in found)
