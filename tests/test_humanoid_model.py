"""The HUBO2+-class humanoid model (models/humanoid/): structure, sizes, meshes, collisions, starts."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.geometry import Convex, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.multibody.tree import RevoluteJoint, RpyFloatingJoint
from pydrake.systems.framework import DiagramBuilder

HUMANOID_DIR = Path(__file__).resolve().parents[1] / "models" / "humanoid"
URDF = HUMANOID_DIR / "humanoid.urdf"
SIDES = ("l", "r")
ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow_pitch", "wrist_yaw", "wrist_pitch")
LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee_pitch", "ankle_pitch", "ankle_roll")
FINGERS = ("thumb", "index", "middle", "ring", "little")

# Documented limits (radians), as in the URDF header and make_humanoid.LIMITS.
EXPECTED_LIMITS = {
    "waist_yaw": (-1.6, 1.6), "neck_yaw": (-1.3, 1.3), "neck_pitch": (-0.6, 0.9),
    "shoulder_pitch": (-math.pi, math.pi / 2), "shoulder_roll": (-0.6, 2.0), "shoulder_yaw": (-1.6, 1.6),
    "elbow_pitch": (-2.6, 0.0), "wrist_yaw": (-2.0, 2.0), "wrist_pitch": (-1.4, 1.4),
    "hip_yaw": (-0.8, 0.8), "hip_roll": (-0.5, 0.5), "hip_pitch": (-1.8, 0.8), "knee_pitch": (0.0, 2.6),
    "ankle_pitch": (-1.3, 1.0), "ankle_roll": (-0.6, 0.6),
}
BIG_SPHERE_RADIUS = 0.15


def expected_joint_names() -> set[str]:
    names = {"waist_yaw", "neck_yaw", "neck_pitch"}
    for s in SIDES:
        names |= {f"{s}_{j}" for j in ARM_JOINTS + LEG_JOINTS}
        names |= {f"{s}_{f}_j{i}" for f in FINGERS for i in (1, 2, 3)}
    return names


def limit_key(joint_name: str) -> str:
    base = joint_name[2:] if joint_name[:2] in ("l_", "r_") else joint_name
    return base


class Humanoid:
    """Humanoid on an RpyFloatingJoint, with the big sphere as world geometry (placed by the starts file)."""

    def __init__(self) -> None:
        self.starts = json.loads((HUMANOID_DIR / "starts.json").read_text())
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self.model = Parser(self.plant).AddModels(str(URDF))[0]
        pelvis = self.plant.GetBodyByName("pelvis")
        self.plant.AddJoint(RpyFloatingJoint("base", self.plant.world_frame(), pelvis.body_frame()))
        self.plant.RegisterCollisionGeometry(
            self.plant.world_body(), RigidTransform(np.array(self.starts["sphere"]["p_PelvisSphere"])),
            Sphere(self.starts["sphere"]["radius"]), "big_sphere", CoulombFriction(0.7, 0.7))
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyContextFromRoot(self.context)

    def set(self, joints: dict[str, float]) -> None:
        """Base at the identity, the given joints set (rad), all others 0."""
        self.plant.SetPositions(self.plant_context, np.zeros(self.plant.num_positions()))
        for name, value in joints.items():
            self.plant.GetJointByName(name).set_angle(self.plant_context, value)

    def X_WB(self, body: str) -> RigidTransform:
        """Pose of a body in world."""
        return self.plant.EvalBodyPoseInWorld(self.plant_context, self.plant.GetBodyByName(body))

    def joint_origin(self, joint: str) -> np.ndarray:
        """World position of a joint's origin (child-side frame)."""
        frame = self.plant.GetJointByName(joint).frame_on_child()
        return frame.CalcPoseInWorld(self.plant_context).translation()

    def pair_distances(self, max_distance: float = 0.05) -> list[tuple[str, str, float]]:
        """(name A, name B, signed distance) for every unfiltered geometry pair within max_distance."""
        sg_context = self.scene_graph.GetMyContextFromRoot(self.context)
        query = self.scene_graph.get_query_output_port().Eval(sg_context)
        inspector = query.inspector()

        def name(gid) -> str:
            if inspector.GetName(gid).endswith("big_sphere"):
                return "big_sphere"
            return self.plant.GetBodyFromFrameId(inspector.GetFrameId(gid)).name()

        return [(name(p.id_A), name(p.id_B), p.distance)
                for p in query.ComputeSignedDistancePairwiseClosestPoints(max_distance)]


@pytest.fixture(scope="module")
def humanoid() -> Humanoid:
    return Humanoid()


def test_parses_with_63_positions(humanoid):
    """The URDF parses in Drake and, with the floating base on the pelvis, has exactly 63 positions."""
    plant = humanoid.plant
    assert plant.num_positions() == 63
    assert plant.num_velocities() == 63
    assert plant.num_bodies() == 1 + 58
    revolute = [plant.get_joint(i) for i in plant.GetJointIndices(humanoid.model)
                if plant.get_joint(i).name() != "base"]
    assert all(isinstance(j, RevoluteJoint) for j in revolute)
    assert len(revolute) == 57


def test_joint_names_and_limits(humanoid):
    """Joint names follow the documented scheme and the limits match the documented table."""
    plant = humanoid.plant
    names = {plant.get_joint(i).name() for i in plant.GetJointIndices(humanoid.model)} - {"base"}
    assert names == expected_joint_names()
    for name in names:
        joint = humanoid.plant.GetJointByName(name)
        lo, hi = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
        key = limit_key(name)
        if key.endswith(("_j1", "_j2", "_j3")):
            expected = (0.0, 1.6)
        else:
            expected = EXPECTED_LIMITS[key]
        assert (lo, hi) == pytest.approx(expected, abs=1e-9), name


def test_root_is_pelvis_and_no_floating_joint_in_urdf():
    """The URDF's root link is the pelvis and the file itself has no floating joint."""
    root = ET.parse(URDF).getroot()
    children = {j.find("child").get("link") for j in root.findall("joint")}
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    assert roots == ["pelvis"]
    assert {j.get("type") for j in root.findall("joint")} == {"revolute"}


def test_sizes_match_the_facts(humanoid):
    """At zero: shoulders 0.144 m off the torso axis, upper arm 0.16, forearm 0.11, hand 0.05 to the finger
    bases, phalanges 32 / 22 mm, pelvis-to-torso 0.2 m and the torso origin 1.0 m above the soles (1 cm)."""
    h = humanoid
    h.set({})
    p_torso = h.X_WB("torso").translation()
    foot = trimesh.load(HUMANOID_DIR / "meshes" / "foot_collision.obj", force="mesh").vertices.T
    sole_z = min(h.X_WB(f"{s}_foot").multiply(foot)[2].min() for s in SIDES)
    assert p_torso[2] - sole_z == pytest.approx(1.0, abs=0.01)
    assert np.linalg.norm(p_torso - h.X_WB("pelvis").translation()) == pytest.approx(0.2, abs=0.01)
    for s, sign in (("l", 1.0), ("r", -1.0)):
        shoulder = h.joint_origin(f"{s}_shoulder_pitch")
        assert sign * (shoulder[1] - p_torso[1]) == pytest.approx(0.144, abs=0.01)
        elbow, wrist = h.joint_origin(f"{s}_elbow_pitch"), h.joint_origin(f"{s}_wrist_pitch")
        assert np.linalg.norm(elbow - shoulder) == pytest.approx(0.16, abs=0.01)
        assert np.linalg.norm(wrist - elbow) == pytest.approx(0.11, abs=0.01)
        base = h.joint_origin(f"{s}_middle_j1")
        assert wrist[2] - base[2] == pytest.approx(0.05, abs=0.01)
        j2, j3 = h.joint_origin(f"{s}_middle_j2"), h.joint_origin(f"{s}_middle_j3")
        assert np.linalg.norm(j2 - base) == pytest.approx(0.032, abs=0.001)
        assert np.linalg.norm(j3 - j2) == pytest.approx(0.022, abs=0.001)


def test_meshes_are_closed_convex_and_moderate():
    """Every link's collision and visual OBJ is watertight, outward-wound (positive volume), at most ~1.6k
    faces, and the collision mesh equals its convex hull."""
    root = ET.parse(URDF).getroot()
    for link in root.findall("link"):
        collision = link.find("collision/geometry/mesh")
        visual = link.find("visual/geometry/mesh")
        assert collision.find("{http://drake.mit.edu}declare_convex") is not None, link.get("name")
        assert link.find("collision/origin").get("xyz") == "0 0 0"
        for element in (collision, visual):
            mesh = trimesh.load(HUMANOID_DIR / element.get("filename"), force="mesh")
            assert mesh.is_watertight and mesh.is_winding_consistent, element.get("filename")
            assert mesh.volume > 0.0 and len(mesh.faces) <= 1600, element.get("filename")
        mesh = trimesh.load(HUMANOID_DIR / collision.get("filename"), force="mesh")
        assert mesh.convex_hull.volume == pytest.approx(mesh.volume, rel=1e-6)


def test_collision_geometry_is_convex_in_scene_graph(humanoid):
    """Each link has exactly one collision geometry and SceneGraph holds it as a Convex shape."""
    inspector = humanoid.scene_graph.model_inspector()
    for index in humanoid.plant.GetBodyIndices(humanoid.model):
        body = humanoid.plant.get_body(index)
        geometries = humanoid.plant.GetCollisionGeometriesForBody(body)
        assert len(geometries) == 1, body.name()
        assert isinstance(inspector.GetShape(geometries[0]), Convex), body.name()


def test_inertias_physically_valid(humanoid):
    """Every link has positive mass and a physically valid rotational inertia; the robot weighs 35-50 kg."""
    total = 0.0
    for index in humanoid.plant.GetBodyIndices(humanoid.model):
        body = humanoid.plant.get_body(index)
        inertia = body.default_spatial_inertia()
        assert inertia.get_mass() > 0.0 and inertia.IsPhysicallyValid(), body.name()
        moments = np.linalg.eigvalsh(inertia.CalcRotationalInertia().CopyToFullMatrix3())
        assert moments.min() > 0.0 and moments.max() <= moments.sum() - moments.max() + 1e-12, body.name()
        total += inertia.get_mass()
    assert 35.0 < total < 50.0


def test_no_unfiltered_self_collision_at_zero(humanoid):
    """At the zero configuration every unfiltered pair of links is apart (positive signed distance)."""
    humanoid.set({})
    self_pairs = [p for p in humanoid.pair_distances() if "big_sphere" not in p[:2]]
    assert self_pairs, "expected some near pairs (neighbouring fingers) to be reported"
    assert min(d for _, _, d in self_pairs) > 0.001


def test_filters_keep_real_collisions(humanoid):
    """Filtering is not blanket: an arm folded through the torso, or one finger bent through its neighbour,
    is reported in collision."""
    humanoid.set({"l_shoulder_roll": -0.6, "l_shoulder_pitch": -0.3})
    assert any({a, b} == {"torso", "l_upper_arm"} and d < 0 for a, b, d in humanoid.pair_distances())
    # The thumb swung fully in front of the palm meets the curled index finger.
    humanoid.set({"l_index_j1": 1.6, "l_thumb_j1": 1.6, "l_thumb_j2": 0.5})
    pairs = humanoid.pair_distances()
    assert any("thumb" in a + b and "index" in a + b and d < 0.0 for a, b, d in pairs)


def test_mirror_convention(humanoid):
    """Equal values on the left and right joints give poses mirrored through the x-z plane."""
    rng = np.random.default_rng(0)
    joints = {}
    for name in expected_joint_names():
        if name.startswith("l_"):
            lo = humanoid.plant.GetJointByName(name).position_lower_limits()[0]
            hi = humanoid.plant.GetJointByName(name).position_upper_limits()[0]
            joints[name] = joints["r_" + name[2:]] = rng.uniform(lo, hi)
    humanoid.set(joints)
    mirror = np.diag([1.0, -1.0, 1.0])
    for link in ("l_palm", "l_index_distal", "l_thumb_distal", "l_foot"):
        X_l, X_r = humanoid.X_WB(link), humanoid.X_WB("r_" + link[2:])
        assert np.allclose(mirror @ X_l.translation(), X_r.translation(), atol=1e-9)
        assert np.allclose(mirror @ X_l.rotation().matrix() @ mirror, X_r.rotation().matrix(), atol=1e-9)


def test_contact_links_sidecar(humanoid):
    """humanoid.json names the root link and 43 existing contact links: the torso and every arm link."""
    sidecar = json.loads((HUMANOID_DIR / "humanoid.json").read_text())
    assert sidecar["root_link"] == "pelvis"
    assert sidecar["num_positions_with_floating_base"] == humanoid.plant.num_positions()
    links = sidecar["contact_links"]
    assert len(links) == len(set(links)) == 43
    assert "torso" in links and "l_palm" in links and "r_little_distal" in links and "l_thigh" not in links
    for name in links:
        humanoid.plant.GetBodyByName(name)


@pytest.mark.parametrize("start", ["close", "far"])
def test_starts_within_limits_and_collision_free(humanoid, start):
    """Each start sets every joint within its limits, has no unfiltered self-collision and does not touch the
    sphere: close has some link within 1.5 cm of it, far keeps every link at least 4 cm away."""
    joints = humanoid.starts[start]
    assert set(joints) == expected_joint_names()
    for name, value in joints.items():
        joint = humanoid.plant.GetJointByName(name)
        lo, hi = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
        assert lo - 1e-9 <= value <= hi + 1e-9, name
    humanoid.set(joints)
    pairs = humanoid.pair_distances(0.3)
    self_pairs = [d for a, b, d in pairs if "big_sphere" not in (a, b)]
    to_sphere = [d for a, b, d in pairs if "big_sphere" in (a, b)]
    assert min(self_pairs) > 0.0
    assert min(to_sphere) > 0.0
    if start == "close":
        assert min(to_sphere) < 0.015
    else:
        assert min(to_sphere) > 0.04


def test_base_places_sphere_at_origin(humanoid):
    """The documented base pose puts the sphere centre at the world origin, 1.1 m above the soles."""
    sphere = humanoid.starts["sphere"]
    assert sphere["radius"] == pytest.approx(BIG_SPHERE_RADIUS, rel=1e-12)
    base = np.array(humanoid.starts["base"])
    assert np.allclose(base[:3], 0.0) and np.allclose(base[3:], -np.array(sphere["p_PelvisSphere"]))
    humanoid.set({})
    p_torso = humanoid.X_WB("torso").translation()
    assert np.allclose(np.array(sphere["p_PelvisSphere"]) - p_torso, sphere["p_TorsoSphere_at_zero_waist"])
