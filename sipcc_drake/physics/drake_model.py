"""The Drake model of a hold check: a discrete SAP plant with hydroelastic contact.

Built from a HoldScene (scene.py):
- the robot from its URDF with the URDF's own collision geometry and transmissions removed,
  its root welded at the base pose, robot gravity off, one actuator per 1-dof joint with SAP's
  implicit PD (HoldSettings.joint_stiffness, joint_damping) and no effort limit;
- each robot link near the object (HoldSettings.contact_link_distance_m) given a COMPLIANT
  hydroelastic Convex of its collision mesh (the mesh's convex hull), the others no collision
  geometry; robot-robot contact filtered out (the solver checked self-collision; the hold check
  is about the object);
  A non-convex link is simulated as its hull too (a compliant tetrahedral mesh would need a .vtk
  volume mesh, and no tetrahedraliser is installed here); a link whose hull exceeds its mesh's
  volume by more than 5 % is named in the notes. Every link of the built-in robots is convex.
- the object a free body with a RIGID hydroelastic Mesh, its true non-convex mesh;
- Coulomb friction mu (static = dynamic) on both sides (the pair's is then mu).
"""

from __future__ import annotations

import logging
import math
import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    CollisionFilterDeclaration,
    Convex,
    GeometrySet,
    Mesh,
    ProximityProperties,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    JacobianWrtVariable,
    PdControllerGains,
    RotationalInertia,
    SpatialInertia,
)
from pydrake.systems.framework import DiagramBuilder

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.physics.scene import HoldLink, HoldScene, links_near_object
from sipcc_drake.physics.settings import HoldSettings
from sipcc_drake.physics.urdf import read_urdf

logger = logging.getLogger(__name__)

OBJECT_BODY_NAME = "held_object"


@dataclass
class DrakeHoldModel:
    """A built hold-check diagram and the handles the simulation needs.

    q_desired: (n_actuators,) joint positions the PD holds, in actuator order, rad or m.
    u_feed_forward: (n_actuators,) feed-forward torques, N*m or N (zeros for the control run).
    contact_links: names of the links given contact geometry.
    """

    diagram: object
    plant: MultibodyPlant
    scene_graph: SceneGraph
    object_body: object
    robot_instance: object | None
    q_desired: np.ndarray
    u_feed_forward: np.ndarray
    robot_positions: np.ndarray
    contact_links: list[str]
    notes: list[str] = field(default_factory=list)


def build_hold_model(
    scene: HoldScene, settings: HoldSettings, *, feed_forward: bool, visualize=None
) -> DrakeHoldModel:
    """Build the diagram (engine_contract.md, steps 1 and 2).

    visualize: None, or a callable (builder, plant, scene_graph) -> None that adds a visualizer
    (the HTML replay passes one; the core path imports no Meshcat).
    """
    notes: list[str] = []
    urdf_text, root_link = None, None
    near: list[HoldLink] = []
    if scene.robot is not None:
        urdf_text, root_link = _stripped_urdf(scene.robot.urdf, keep_visuals=visualize is not None)
        near = _links_near_object_once(scene, settings.contact_link_distance_m)
        concave = _concave_links(near)
        if concave:
            notes.append(
                "links far from convex, simulated as their convex hulls (hull volume / mesh volume): "
                + ", ".join(f"{name} {ratio:.2f}" for name, ratio in concave)
            )
        notes.append(
            f"{len(near)} of {len(scene.robot.links)} candidate links given contact geometry "
            f"(within {settings.contact_link_distance_m * 1000:.0f} mm of the object or loaded)"
        )
        kinematics = _Kinematics(scene, urdf_text, root_link)
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=settings.time_step_s,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        sap_near_rigid_threshold=settings.drake_sap_near_rigid_threshold,
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    plant.mutable_gravity_field().set_gravity_vector(np.asarray(scene.gravity_W, dtype=float))
    friction = CoulombFriction(scene.friction, scene.friction)
    robot_instance = None
    actuated = []
    if scene.robot is not None:
        robot_instance = _add_robot(plant, scene, urdf_text, root_link)
        plant.set_gravity_enabled(robot_instance, False)
        for k, link in enumerate(near):
            body = plant.GetBodyByName(link.name, robot_instance)
            X_BG = kinematics.X_WB(link.name).inverse().multiply(RigidTransform(link.X_WG))
            props = ProximityProperties()
            AddContactMaterial(
                dissipation=settings.drake_hunt_crossley_dissipation_s_per_m,
                friction=friction,
                properties=props,
            )
            AddCompliantHydroelasticProperties(
                settings.drake_link_resolution_hint_m, settings.drake_hydroelastic_modulus_pa, props
            )
            if settings.drake_margin_m > 0.0:
                props.AddProperty("hydroelastic", "margin", settings.drake_margin_m)
            plant.RegisterCollisionGeometry(
                body, X_BG, Convex(str(_drake_mesh_path(link.mesh_path))),
                _geometry_name(link.name, k, near), props,
            )
        actuated = _add_actuators(plant, robot_instance, settings)
    obj = scene.object
    inertia = SpatialInertia.MakeFromCentralInertia(
        obj.mass, np.asarray(obj.com_O, dtype=float), RotationalInertia(*_inertia_moments(obj.inertia_com_O))
    )
    object_instance = plant.AddModelInstance(OBJECT_BODY_NAME)
    body = plant.AddRigidBody(OBJECT_BODY_NAME, object_instance, inertia)
    props = ProximityProperties()
    AddContactMaterial(friction=friction, properties=props)
    AddRigidHydroelasticProperties(settings.drake_object_resolution_hint_m, props)
    plant.RegisterCollisionGeometry(
        body, RigidTransform(), Mesh(str(_drake_mesh_path(obj.mesh_path))), "object", props
    )
    if visualize is not None:
        plant.RegisterVisualGeometry(
            body,
            RigidTransform(),
            Mesh(str(_drake_mesh_path(obj.mesh_path))),
            "object_visual",
            np.array([0.55, 0.7, 0.95, 0.6]),
        )
    if robot_instance is not None:
        robot_geometry = GeometrySet(
            [
                g
                for b in plant.GetBodyIndices(robot_instance)
                for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))
            ]
        )
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(robot_geometry)
        )
    plant.Finalize()
    if visualize is not None:
        visualize(builder, plant, scene_graph)
    diagram = builder.Build()

    n_u = plant.num_actuators()
    q_desired = np.zeros(n_u)
    u_ff = np.zeros(n_u)
    robot_positions = np.zeros(0)
    if robot_instance is not None:
        tau = kinematics.feed_forward_torques() if feed_forward else {}
        missing = sorted(set(scene.robot.joint_positions) - {j.name() for j in actuated})
        if missing:
            raise InputError(
                f"{scene.source}: q names joints that {scene.robot.urdf} does not move: {', '.join(missing)}"
            )
        unset = [j.name() for j in actuated if j.name() not in scene.robot.joint_positions]
        if unset:
            notes.append(f"joints not in q held at 0: {', '.join(unset)}")
        for joint in actuated:
            actuator = plant.get_joint_actuator(_actuator_index(plant, joint))
            k = actuator.input_start()
            q_desired[k] = scene.robot.joint_positions.get(joint.name(), 0.0)
            u_ff[k] = tau.get(joint.name(), 0.0)
        sim_context = plant.CreateDefaultContext()
        q = plant.GetPositions(sim_context)
        for joint in actuated:
            q[joint.position_start()] = scene.robot.joint_positions.get(joint.name(), 0.0)
        plant.SetPositions(sim_context, q)
        robot_positions = plant.GetPositions(sim_context, robot_instance)
        loaded = [
            c.distance_m
            for c in scene.robot.contacts
            if np.linalg.norm(c.force_W) > 1e-6 and np.isfinite(c.distance_m)
        ]
        if loaded:
            notes.append(
                f"the result reports its loaded contacts {min(loaded) * 1000:.2f} to "
                f"{max(loaded) * 1000:.2f} mm "
                "off their links (negative: inside); the simulation starts from these gaps"
            )
        if feed_forward:
            notes.append(
                f"feed-forward torques from {len(scene.robot.contacts)} contact forces: "
                f"max |tau| {np.abs(u_ff).max() if n_u else 0.0:.3g} N*m"
            )
    return DrakeHoldModel(
        diagram,
        plant,
        scene_graph,
        body,
        robot_instance,
        q_desired,
        u_ff,
        robot_positions,
        [link.name for link in near],
        notes,
    )


#: id(scene) -> (weak reference to the scene, distance, its links near the object): the feed-forward
#: and control runs of one check select the same links, and the selection is not cheap.
_NEAR_LINKS: dict[int, tuple[weakref.ref, float, list[HoldLink]]] = {}


def _geometry_name(link_name: str, k: int, links: list[HoldLink]) -> str:
    """Scene-graph name of the contact geometry near[k]: a link with several collision geometries
    (the Panda's fingers) registers each under its own name, the first under the link's alone."""
    earlier = sum(1 for link in links[:k] if link.name == link_name)
    return f"hold_{link_name}" if earlier == 0 else f"hold_{link_name}_{earlier}"


def _links_near_object_once(scene: HoldScene, distance_m: float) -> list[HoldLink]:
    hit = _NEAR_LINKS.get(id(scene))
    if hit is not None and hit[0]() is scene and hit[1] == distance_m:
        return hit[2]
    near = links_near_object(scene, distance_m)
    if len(_NEAR_LINKS) > 16:
        _NEAR_LINKS.clear()
    _NEAR_LINKS[id(scene)] = (weakref.ref(scene), distance_m, near)
    return near


def _concave_links(links: list[HoldLink], tolerance: float = 0.05) -> list[tuple[str, float]]:
    """(name, hull volume / mesh volume) of the links whose convex hull exceeds their mesh by > tolerance."""
    import trimesh

    out = []
    for link in links:
        mesh = trimesh.load(str(link.mesh_path), force="mesh")
        volume = abs(float(mesh.volume))
        if volume <= 0.0:
            continue
        ratio = float(mesh.convex_hull.volume) / volume
        if ratio > 1.0 + tolerance:
            out.append((link.name, ratio))
    return out


def _actuator_index(plant: MultibodyPlant, joint):
    return plant.GetJointActuatorByName(f"hold_{joint.name()}", joint.model_instance()).index()


def _add_robot(plant: MultibodyPlant, scene: HoldScene, urdf_text: str, root_link: str):
    parser = Parser(plant)
    if "package://" in urdf_text:
        parser.package_map().PopulateUpstreamToDrake(str(scene.robot.urdf))
    try:
        (instance,) = parser.AddModelsFromString(urdf_text, "urdf")
    except RuntimeError as e:
        raise ModelError(f"robot.urdf: Drake cannot load {scene.robot.urdf}: {e}") from e
    root = plant.GetBodyByName(root_link, instance)
    plant.WeldFrames(plant.world_frame(), root.body_frame(), RigidTransform(scene.robot.X_WBase))
    return instance


def _add_actuators(plant: MultibodyPlant, instance, settings: HoldSettings) -> list:
    """One PD actuator per 1-dof joint (no effort limit): SAP integrates the PD implicitly."""
    joints = []
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if joint.num_velocities() == 0:
            continue
        if joint.num_velocities() != 1:
            raise ModelError(
                f"robot.urdf: joint {joint.name()} has {joint.num_velocities()} degrees of freedom; "
                "the hold check holds 1-dof joints only"
            )
        actuator = plant.AddJointActuator(f"hold_{joint.name()}", joint, math.inf)
        actuator.set_controller_gains(PdControllerGains(p=settings.joint_stiffness, d=settings.joint_damping))
        joints.append(joint)
    return joints


class _Kinematics:
    """A robot-only plant at q (base welded), for link poses and the feed-forward Jacobians."""

    def __init__(self, scene: HoldScene, urdf_text: str, root_link: str):
        self.scene = scene
        self.plant = MultibodyPlant(0.0)
        self.instance = _add_robot(self.plant, scene, urdf_text, root_link)
        self.plant.Finalize()
        self.context = self.plant.CreateDefaultContext()
        names = {}
        for index in self.plant.GetJointIndices(self.instance):
            joint = self.plant.get_joint(index)
            if joint.num_positions() == 1:
                names[joint.name()] = joint
        for name, value in scene.robot.joint_positions.items():
            if name in names:
                q = self.plant.GetPositions(self.context)
                q[names[name].position_start()] = value
                self.plant.SetPositions(self.context, q)
        self.joints = names

    def X_WB(self, link_name: str) -> RigidTransform:
        try:
            body = self.plant.GetBodyByName(link_name, self.instance)
        except RuntimeError as e:
            raise InputError(
                f"{self.scene.source}: links[].name {link_name!r} is not a link of {self.scene.robot.urdf}"
            ) from e
        return self.plant.EvalBodyPoseInWorld(self.context, body)

    def feed_forward_torques(self) -> dict[str, float]:
        """{joint name: tau} with tau = sum_i J_i(p_i)^T f_i, f_i the force on the object (N*m or N)."""
        plant = self.plant
        tau = np.zeros(plant.num_velocities())
        world = plant.world_frame()
        for contact in self.scene.robot.contacts:
            body = plant.GetBodyByName(contact.link, self.instance)
            X_WB = plant.EvalBodyPoseInWorld(self.context, body)
            p_BP = X_WB.inverse().multiply(np.asarray(contact.point_W, dtype=float))
            J = plant.CalcJacobianTranslationalVelocity(
                self.context, JacobianWrtVariable.kV, body.body_frame(), p_BP, world, world
            )
            tau += J.T @ np.asarray(contact.force_W, dtype=float)
        return {name: float(tau[joint.velocity_start()]) for name, joint in self.joints.items()}


def _stripped_urdf(urdf: Path, *, keep_visuals: bool) -> tuple[str, str]:
    """Return the URDF's text without collision geometry or transmissions, and its root link.

    Mesh paths become file:// URIs (a model parsed from a string has no directory of its own).
    """
    tree = read_urdf(urdf)
    root = tree.getroot()
    for link in root.findall("link"):
        for tag in ("collision",) if keep_visuals else ("collision", "visual"):
            for element in link.findall(tag):
                link.remove(element)
    for element in root.findall("transmission"):
        root.remove(element)
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name:  # a string model needs URIs: file:// for a plain path
            mesh.set("filename", (urdf.parent / name).resolve().as_uri())
    children = {
        joint.find("child").get("link") for joint in root.findall("joint") if joint.find("child") is not None
    }
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise ModelError(f"robot.urdf: {urdf} has {len(roots)} root links ({', '.join(roots)}); expected one")
    return ET.tostring(root, encoding="unicode"), roots[0]


def _drake_mesh_path(path: Path) -> Path:
    """Drake's Mesh/Convex take .obj (and .vtk, .gltf): other formats are converted once, beside a cache."""
    path = Path(path)
    if path.suffix.lower() in (".obj", ".vtk", ".gltf"):
        return path
    from sipcc_drake.physics._mesh_cache import obj_copy

    return obj_copy(path)


def _inertia_moments(inertia: np.ndarray) -> tuple[float, ...]:
    m = np.asarray(inertia, dtype=float)
    return (m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2])
