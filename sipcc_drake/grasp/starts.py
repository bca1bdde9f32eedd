"""Start configurations computed from the object alone: palm facing it from the side.

A robot's grasp sidecar (``<robot>.grasp.json`` beside its description) says
where its palm is and how it opens:

* ``palm_normal_B`` / ``palm_closing_B``: unit axes in the root body frame B:
  the way the palm faces, and the way its fingers close (the single-finger side
  is +closing; it is put on top, since a lone finger underneath fails more
  often, paper Sec. V);
* ``palm_face_offset``: m, distance from B's origin to the palm face along the normal;
* ``palm_half_extents``: m, half width and half height of the area in front of
  the palm that must be clear of the object;
* ``joints_close`` / ``joints_far``: joint values of the two starts.

``close`` puts the palm face ``standoff`` from the object's nearest point in
front of it, at the height of the centre of mass; ``far`` backs off by
``far_extra_standoff`` more and turns the palm by ``far_yaw`` about the vertical
and ``far_roll`` about the approach direction.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from sipcc_drake.errors import InputError, ModelError

if TYPE_CHECKING:
    from sipcc_drake.grasp.setup import GraspSetup


@dataclass(frozen=True)
class StartSettings:
    """How `close` and `far` are placed.

    approach_W: the approach direction, world, unit-free (normalised): the horizontal direction
        in which the palm moves toward the object, so the palm faces the object along it and a
        start is backed off against it (back_off).
    standoff: m, palm-to-object gap of the close start.
    far_extra_standoff: m, added gap of the far start.
    far_yaw, far_roll: rad, turn of the far start.
    """

    approach_W: tuple[float, float, float] = (1.0, 0.0, 0.0)
    standoff: float = 0.01
    far_extra_standoff: float = 0.05
    far_yaw: float = np.deg2rad(20.0)
    far_roll: float = np.deg2rad(15.0)


@dataclass(frozen=True)
class PalmSpec:
    """A robot's palm, read from its grasp sidecar (see module docstring) or a hand description.

    origin_B: (3,) m, the palm face's centre in B when it is not on the normal through B's
    origin (a hand description's palm frame, grasp.hand_palm); None: face_offset * normal_B.
    opening: m, the widest object extent along the grip axis that fits the open hand
    (ranks the auto start candidates, grasp.auto_starts); None: not known.
    grip_B: (3,) unit in B, across the normal: the line on which the open fingers close on the
    object (grasp.hand_palm.grip_axis): closing_B when the fingertips spread along it, the
    palm's lateral axis for a parallel gripper whose frame's closing axis lies across its
    fingers (the Panda hand's ``panda_hand_tcp``). None: closing_B.
    """

    normal_B: np.ndarray
    closing_B: np.ndarray
    face_offset: float
    half_extents: tuple[float, float]
    joints: dict[str, dict[str, float]]
    origin_B: np.ndarray | None = None
    opening: float | None = None
    grip_B: np.ndarray | None = None

    def grip_in_palm(self) -> tuple[float, float]:
        """The grip axis's components along closing_B and along the lateral axis normal_B x closing_B."""
        if self.grip_B is None:
            return (1.0, 0.0)
        grip = np.asarray(self.grip_B, dtype=float)
        lateral = np.cross(self.normal_B, self.closing_B)
        along = np.array([grip @ self.closing_B, grip @ lateral])
        return tuple(float(v) for v in along / np.linalg.norm(along))

    def face_B(self) -> np.ndarray:
        """(3,) m: the palm face's centre in the root body frame B."""
        if self.origin_B is not None:
            return np.asarray(self.origin_B, dtype=float)
        return self.face_offset * np.asarray(self.normal_B, dtype=float)

    @staticmethod
    def load(path: Path) -> "PalmSpec":
        """The palm of a robot from its grasp sidecar; ModelError if missing or malformed."""
        path = Path(path)
        if not path.is_file():
            raise ModelError(f"grasp sidecar {path} not found: it says where the palm is")
        try:
            return PalmSpec.from_dict(json.loads(path.read_text()), path)
        except json.JSONDecodeError as e:
            raise ModelError(f"grasp sidecar {path}: not valid JSON ({e})") from e

    @staticmethod
    def from_dict(data: dict, path: Path) -> "PalmSpec":
        """The palm fields of a parsed sidecar (path names it in errors)."""
        try:
            return PalmSpec(
                normal_B=_unit(data["palm_normal_B"]),
                closing_B=_unit(data["palm_closing_B"]),
                face_offset=float(data["palm_face_offset"]),
                half_extents=tuple(float(v) for v in data["palm_half_extents"]),
                joints={k: dict(data[f"joints_{k}"]) for k in ("close", "far")},
            )
        except (KeyError, TypeError, ValueError) as e:
            raise ModelError(f"grasp sidecar {path}: missing or bad field ({e})") from e


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    return v / np.linalg.norm(v)


def palm_pose(points_W: np.ndarray, com_W: np.ndarray, palm: PalmSpec, approach_W,
              standoff: float) -> RigidTransform:
    """Pose X_WB of the root so the palm faces the object at ``standoff`` in front of it.

    approach_W roughly horizontal (InputError otherwise); the closing axis points up.
    """
    a = _unit(approach_W)
    up = np.array([0.0, 0.0, 1.0])
    if abs(a @ up) > 0.9:
        raise InputError("approach_W must be roughly horizontal (palm facing from the side)")
    a = _unit(a - (a @ up) * up)
    return palm_pose_along(points_W, com_W, palm, a, up, standoff)


def palm_pose_along(points_W: np.ndarray, com_W: np.ndarray, palm: PalmSpec, approach_W, closing_W,
                    standoff: float) -> RigidTransform:
    """X_WB with the palm normal along approach_W and its closing axis along closing_W (world).

    approach_W, closing_W: (3,) perpendicular unit vectors. The palm face is put ``standoff`` (m)
    in front of the nearest object point in the area in front of the palm (palm.half_extents
    across and along the closing axis), on the line through com_W along the approach.
    """
    a = np.asarray(approach_W, dtype=float)
    c = np.asarray(closing_W, dtype=float)
    # World axes the palm normal and closing axis map to.
    R_W_target = np.column_stack([a, c, np.cross(a, c)])
    R_B_source = np.column_stack([palm.normal_B, palm.closing_B, np.cross(palm.normal_B, palm.closing_B)])
    R_WB = R_W_target @ R_B_source.T
    lateral = np.cross(a, c)
    rel = points_W - com_W
    in_front = (np.abs(rel @ lateral) <= palm.half_extents[0]) & (np.abs(rel @ c) <= palm.half_extents[1])
    along = rel @ a
    nearest = along[in_front].min() if np.any(in_front) else along.min()
    face_W = com_W + (nearest - standoff) * a
    p_WB = face_W - R_WB @ palm.face_B()
    return RigidTransform(RotationMatrix.ProjectToRotationMatrix(R_WB) if palm.origin_B is not None
                          else RotationMatrix(R_WB), p_WB)


def start_configuration(
    kind: str,
    scene,
    points_W: np.ndarray,
    com_W: np.ndarray,
    palm: PalmSpec,
    settings: StartSettings = StartSettings(),
) -> np.ndarray:
    """q of the named start (``close`` or ``far``) for the robot in ``scene``."""
    if kind not in ("close", "far"):
        raise InputError(f"start {kind!r}: expected 'close' or 'far'")
    standoff = settings.standoff + (settings.far_extra_standoff if kind == "far" else 0.0)
    X_WB = palm_pose(points_W, com_W, palm, settings.approach_W, standoff)
    if kind == "far":
        a = _unit(settings.approach_W)
        turn = RotationMatrix.MakeZRotation(settings.far_yaw)
        roll = RotationMatrix(_axis_angle(a, settings.far_roll))
        R = turn @ roll @ X_WB.rotation()
        # Turn about the object's centre of mass, so the palm still faces it.
        p = com_W + (turn @ roll).multiply(X_WB.translation() - com_W)
        X_WB = RigidTransform(R, p)
    return configuration_from(scene, X_WB, palm.joints[kind])


def back_off(setup: GraspSetup, q: np.ndarray, settings: StartSettings, max_steps: int = 50) -> np.ndarray:
    """Move a computed start away from the object until no link is closer than half the standoff.

    The palm pose keeps the palm clear, but flexed fingers of a wide object may
    still reach into it; a start is meant to be near, not inside.
    """
    approach = np.asarray(settings.approach_W, dtype=float)
    approach = approach / np.linalg.norm(approach)
    if setup.scene.base_reference_R_W is not None:  # base x, y, z are measured in the reference
        approach = setup.scene.base_reference_R_W.T @ approach
    base = [i for i, name in enumerate(setup.scene.q_names()) if name in ("base_x", "base_y", "base_z")]
    if len(base) != 3:
        return q
    q = q.copy()
    clearance = 0.5 * settings.standoff
    for _ in range(max_steps):
        _, g = setup.distance.deepest_points(q)
        worst = float(np.min(g))
        if worst >= clearance:
            break
        q[base] -= (clearance - worst + 1e-3) * approach
    return q


def back_off_along(setup: GraspSetup, q: np.ndarray, approach_W) -> np.ndarray:
    """back_off along approach_W with the default standoff (auto start candidates)."""
    return back_off(setup, q, StartSettings(approach_W=tuple(float(v) for v in approach_W)))


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = _unit(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def configuration_from(scene, X_WB: RigidTransform, joint_values: dict[str, float]) -> np.ndarray:
    """q with the root body at X_WB in world and the named joints set (others at their defaults).

    The base entries are measured about the scene's base reference (if it has one). The joint
    values are made consistent with the robot (joint_posture): clipped into the joint limits,
    and each mimic joint set from the joint it mimics.
    """
    plant = scene.plant
    context = plant.CreateDefaultContext()
    base = [
        plant.get_joint(i)
        for i in plant.GetJointIndices()
        if plant.get_joint(i).type_name() == "rpy_floating"
    ]
    if len(base) != 1:
        raise ModelError("a start from a palm pose needs exactly one RpyFloatingJoint base")
    # The joint moves a frame F fixed on the root body B (see RobotModel.base_frame_rpy)
    # relative to its parent P: world, or the scene's base reference frame fixed on world.
    X_BF = base[0].frame_on_child().GetFixedPoseInBodyFrame()
    X_PF = X_WB.multiply(X_BF)  # = X_WF
    parent = base[0].frame_on_parent()
    if parent.index() != plant.world_frame().index():
        X_PF = parent.CalcPoseInWorld(context).InvertAndCompose(X_PF)
    base[0].SetPose(context, X_PF)
    return joint_posture(scene, plant.GetPositions(context), joint_values)


def joint_posture(scene, q: np.ndarray, joint_values: dict[str, float], where: str = "start") -> np.ndarray:
    """A copy of q with the named joints set, clipped into their limits and mimic-consistent.

    joint_values: {joint name: value}, rad or m, each a single-position joint of the robot
    (ModelError naming ``where`` otherwise). Every joint's value is clipped into its limits, then
    each mimic joint (the robot's couplings) is set to multiplier * q[mimicked] + offset, and
    clipped again. The floating base's entries are left as they are.
    """
    plant = scene.plant
    q = np.array(q, dtype=float)
    for name, value in joint_values.items():
        if not plant.HasJointNamed(name, scene.robot_instance):
            joints = sorted(plant.get_joint(i).name() for i in plant.GetJointIndices(scene.robot_instance)
                            if plant.get_joint(i).num_positions() == 1)
            raise ModelError(f"{where} names joint {name!r}, which robot {scene.robot.name!r} does not have; "
                             f"its joints: {joints}")
        joint = plant.GetJointByName(name, scene.robot_instance)
        if joint.num_positions() != 1:
            raise ModelError(f"{where} names joint {name!r}, which has {joint.num_positions()} positions; "
                             "a posture sets single-position (revolute or prismatic) joints")
        q[joint.position_start()] = float(value)
    lower, upper = scene.joint_limits()
    base = _floating_positions(scene)
    clipped = np.clip(q, lower, upper)
    clipped[base] = q[base]
    instance = scene.robot_instance
    for joint, mimicked, multiplier, offset in scene.robot.couplings:
        if plant.HasJointNamed(joint, instance) and plant.HasJointNamed(mimicked, instance):
            a = plant.GetJointByName(joint, instance).position_start()
            b = plant.GetJointByName(mimicked, instance).position_start()
            clipped[a] = np.clip(multiplier * clipped[b] + offset, lower[a], upper[a])
    return clipped


def _floating_positions(scene) -> np.ndarray:
    """Indices into q of the floating joints' positions (none for a fixed robot)."""
    plant = scene.plant
    out = []
    for i in plant.GetJointIndices():
        joint = plant.get_joint(i)
        if joint.type_name() in ("rpy_floating", "quaternion_floating"):
            out.extend(range(joint.position_start(), joint.position_start() + joint.num_positions()))
    return np.array(sorted(set(out)), dtype=np.int64)
