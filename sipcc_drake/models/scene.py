"""The Drake scene of a grasp: the robot (on a floating base) and the object welded to world.

Frames: the robot's base body B (the gripper's palm) gets a free-floating
RpyFloatingJoint to world, q = [roll, pitch, yaw, x, y, z] first, then the robot's own joints
in Drake's order. With a base reference R_WP (models.base_reference) the joint's parent is a
frame P fixed on world, turned by R_WP, and the base entries are measured about it. An object
O is welded to world at X_WO. Units are SI (metres, kilograms).
The robot's contact links are its collision meshes (geometry.plant_links).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from pydrake.geometry import Mesh, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    ModelInstanceIndex,
    RigidBody,
    RpyFloatingJoint,
)
from pydrake.systems.framework import Diagram, DiagramBuilder

from sipcc_drake.errors import ModelError
from sipcc_drake.geometry.plant_links import collision_mesh_links
from sipcc_drake.gravity import GRAVITY_W  # re-exported as sipcc_drake.models.GRAVITY_W
from sipcc_drake.models.base_reference import reference_matrix
from sipcc_drake.models.objects import ObjectModel, spatial_inertia
from sipcc_drake.models.robots import RobotModel

#: Bounds the scene puts on the floating base's roll/yaw (rad): wide enough to wrap once
#: either way without a hard stop at +/-pi.
BASE_ANGLE_LIMIT = 2.0 * math.pi
#: Pitch is kept within +/-(pi/2 - this) rad, off the RPY singularity at +/-90 degrees.
BASE_PITCH_MARGIN = 0.05
FLOATING_JOINT_NAME = "base"
FLOATING_Q_NAMES = ("base_roll", "base_pitch", "base_yaw", "base_x", "base_y", "base_z")


class ContactLink(NamedTuple):
    """A robot collision mesh that can touch the object: its body, file and pose X_BG in B."""

    body: RigidBody
    mesh_path: Path
    X_BG: RigidTransform


@dataclass
class Scene:
    """A built Drake diagram holding the robot and the object welded to world at X_WO.

    The plant's position vector q is the robot's (the welded object adds none): with a floating
    base it starts [roll, pitch, yaw, x, y, z] (rad, m) of the base frame in world, or about
    the world-fixed frame turned by base_reference_R_W when that is set.
    """

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    robot_instance: ModelInstanceIndex
    object_instance: ModelInstanceIndex
    robot: RobotModel
    object: ObjectModel
    X_WO: RigidTransform
    contact_links: list[ContactLink]
    base_body: RigidBody
    object_body: RigidBody
    #: (3, 3) R_WP of the frame the floating base's rpy and xyz are measured about; None: world.
    base_reference_R_W: np.ndarray | None = None
    #: contact_geometry_names[i]: the SceneGraph name of contact_links[i]'s collision geometry
    #: (a body with several collision geometries has several contact links).
    contact_geometry_names: list[str] = dataclasses.field(default_factory=list)

    def q_names(self) -> list[str]:
        """Names of the entries of q in order: base_roll..base_z (if floating), then joint names."""
        names = [""] * self.plant.num_positions()
        for index in self.plant.GetJointIndices():
            joint = self.plant.get_joint(index)
            start, n = joint.position_start(), joint.num_positions()
            if n == 0:
                continue
            if joint.name() == FLOATING_JOINT_NAME and isinstance(joint, RpyFloatingJoint):
                labels = list(FLOATING_Q_NAMES)
            elif n == 1:
                labels = [joint.name()]
            else:
                labels = [f"{joint.name()}_{joint.position_suffix(i)}" for i in range(n)]
            names[start:start + n] = labels
        return names

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds on q, (nq,) each, rad or m.

        Robot joints: the description's limits. Floating base: x, y, z unbounded; roll and yaw
        within +/-2*pi; pitch within +/-(pi/2 - 0.05) to stay off the RPY singularity.
        """
        return self.plant.GetPositionLowerLimits(), self.plant.GetPositionUpperLimits()

    def default_q(self) -> np.ndarray:
        """The plant's default positions (base at the world origin, joints at 0), clipped into limits."""
        lower, upper = self.joint_limits()
        return np.clip(self.plant.GetDefaultPositions(), lower, upper)


def _base_body(plant: MultibodyPlant, instance: ModelInstanceIndex, path: Path) -> RigidBody | None:
    """The robot's root body (not the child of any joint), or None if it is attached to world."""
    bodies = plant.GetBodyIndices(instance)
    if not bodies:
        raise ModelError(f"robot description {str(path)!r} has no links; a robot needs at least one "
                         "link with collision meshes")
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(instance)}
    roots = [plant.get_body(b) for b in bodies if b not in children]
    if len(roots) > 1:
        raise ModelError(f"robot description {str(path)!r} has {len(roots)} root links "
                         f"({', '.join(b.name() for b in roots)}); one tree is accepted")
    return roots[0] if roots else None


def build_scene(robot: RobotModel, obj: ObjectModel, X_WO: RigidTransform | None = None, *,
                time_step: float = 0.0, register_object_collision: bool = False,
                cache_dir: str | Path | None = None,
                base_reference_R_W: np.ndarray | None = None) -> Scene:
    """Build plant + scene graph with the robot (floating if asked) and the object welded at X_WO.

    The object's mesh is always visual geometry and is collision geometry only when
    register_object_collision (so robot self-collision queries do not see it by default).
    Gravity is -9.8 m/s^2 along world z. The plant is finalized and the diagram built.
    contact_links: the robot's collision geometries (meshes at any scale, boxes, spheres,
    cylinders, capsules) as closed meshes in body index order, read off the plant by
    geometry.plant_links.collision_mesh_links (ModelError for an in-memory mesh).
    The robot is parsed from robot.drake_path (the description or its rewritten copy).
    cache_dir: where the object's parsed mesh and inertia, and the robot's converted contact
    meshes, are cached (default as for cache.default_cache_dir()).
    base_reference_R_W: (3, 3) rotation R_WP; the floating joint's parent becomes the frame
    ``base_reference`` fixed on world at the origin with that orientation, so q's base entries
    are measured about it (models.base_reference). None (or the identity): the parent is world.
    """
    X_WO = RigidTransform() if X_WO is None else X_WO
    if base_reference_R_W is not None:
        base_reference_R_W = reference_matrix(base_reference_R_W, "base_reference_R_W")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    try:
        instances = Parser(plant).AddModels(str(robot.drake_path))
    except Exception as e:  # Drake reports parse errors as RuntimeError with its own message
        raise ModelError(f"robot description {str(robot.description_path)!r} could not be parsed: {e}") from e
    if len(instances) != 1:
        raise ModelError(f"robot description {str(robot.description_path)!r} defines "
                         f"{len(instances)} models; exactly one is accepted")
    robot_instance = instances[0]
    base = _base_body(plant, robot_instance, robot.description_path)
    if robot.floating_base:
        if base is None:
            raise ModelError(f"robot description {str(robot.description_path)!r} joins its root link to "
                             "world; the grasp moves the robot on a floating base it adds itself: remove "
                             "that joint (or the world link) from the description")
        child = base.body_frame()
        if any(robot.base_frame_rpy):
            child = plant.AddFrame(FixedOffsetFrame(
                "floating_base_frame", base.body_frame(),
                RigidTransform(RotationMatrix(RollPitchYaw(robot.base_frame_rpy)), np.zeros(3))))
        parent = plant.world_frame()
        if base_reference_R_W is not None:
            parent = plant.AddFrame(FixedOffsetFrame(
                "base_reference", plant.world_frame(),
                RigidTransform(RotationMatrix(base_reference_R_W), np.zeros(3))))
        joint = plant.AddJoint(RpyFloatingJoint(FLOATING_JOINT_NAME, parent, child))
        pitch = math.pi / 2 - BASE_PITCH_MARGIN
        joint.set_position_limits([-BASE_ANGLE_LIMIT, -pitch, -BASE_ANGLE_LIMIT, -np.inf, -np.inf, -np.inf],
                                  [BASE_ANGLE_LIMIT, pitch, BASE_ANGLE_LIMIT, np.inf, np.inf, np.inf])
    elif base is not None:
        plant.WeldFrames(plant.world_frame(), base.body_frame())
    if not robot.floating_base:
        base_reference_R_W = None
    if base is None:  # attached to world by its own description: report its first body
        base = plant.get_body(plant.GetBodyIndices(robot_instance)[0])
    instance_name = obj.name if not plant.HasModelInstanceNamed(obj.name) else f"{obj.name}_object"
    object_instance = plant.AddModelInstance(instance_name)
    object_body = plant.AddRigidBody(obj.name, object_instance, spatial_inertia(obj, cache_dir))
    plant.WeldFrames(plant.world_frame(), object_body.body_frame(), X_WO)
    plant.RegisterVisualGeometry(object_body, RigidTransform(), Mesh(str(obj.mesh_path)),
                                 f"{obj.name}_visual", np.array([0.75, 0.8, 0.9, 0.6]))
    if register_object_collision:
        plant.RegisterCollisionGeometry(object_body, RigidTransform(), Mesh(str(obj.mesh_path)),
                                        f"{obj.name}_collision", CoulombFriction(obj.friction, obj.friction))
    plant.mutable_gravity_field().set_gravity_vector(np.array(GRAVITY_W))
    plant.Finalize()
    diagram = builder.Build()
    robot_bodies = [plant.get_body(index) for index in plant.GetBodyIndices(robot_instance)]
    found = collision_mesh_links(plant, scene_graph, robot_bodies, cache_dir=cache_dir)
    contact_links = [ContactLink(link.body, link.mesh_path, link.X_BG) for link in found]
    return Scene(diagram=diagram, plant=plant, scene_graph=scene_graph, robot_instance=robot_instance,
                 object_instance=object_instance, robot=robot, object=obj, X_WO=X_WO,
                 contact_links=contact_links, base_body=base, object_body=object_body,
                 base_reference_R_W=base_reference_R_W,
                 contact_geometry_names=[link.geometry_name for link in found])
