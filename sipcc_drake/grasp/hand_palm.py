"""A hand description (models.hand_description) applied to a built scene: palm, opening, inference.

* ``palm_spec(hand, scene)``: the PalmSpec the starts use (grasp.starts), in the root body B:
  the palm frame's link or frame located on the plant, its pose in B taken in the pre-grasp
  posture, the postures checked against the robot's joints.
* ``infer_hand_description(scene)``: a description from the robot's tree alone, for a robot
  given without one (docs/hand.md, "Inference").
* ``grip_axis(scene, palm, joints)``: the line on which the open fingers close (closing or lateral).
* ``hand_opening(scene, palm, joints)``: how wide the open hand is along that line.

Errors in a description (an unknown link, frame or joint) are InputErrors naming the file and
the field, listing the names the robot has.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
from pydrake.math import RigidTransform

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.geometry.mesh_io import load_mesh_bounds
from sipcc_drake.grasp.starts import PalmSpec, joint_posture
from sipcc_drake.models.hand_description import (
    DEFAULT_PALM_HALF_EXTENTS,
    HandDescription,
    PalmFrame,
)

logger = logging.getLogger(__name__)


def _where(hand: HandDescription) -> str:
    return f"hand description {str(hand.source)!r}" if hand.source is not None else "hand description"


def robot_frames(scene) -> list[str]:
    """Names of the robot's links and frames (what ``palm.frame`` / ``palm.link`` may name)."""
    plant = scene.plant
    return sorted({plant.get_frame(i).name() for i in plant.GetFrameIndices(scene.robot_instance)
                   if plant.get_frame(i).name()})


def robot_joints(scene) -> list[str]:
    """Names of the robot's single-position joints (what a posture may name)."""
    plant = scene.plant
    return sorted(plant.get_joint(i).name() for i in plant.GetJointIndices(scene.robot_instance)
                  if plant.get_joint(i).num_positions() == 1)


def check_hand_names(hand: HandDescription, scene, contact_link_names: list[str] | None = None) -> None:
    """InputError naming the field of ``hand`` that names a link, frame or joint the robot lacks.

    contact_link_names: the links that have collision geometry (the names collision_link_names
    and clear_link_names may use); None: every link of the robot.
    """
    where, plant = _where(hand), scene.plant
    frames = robot_frames(scene)
    if hand.palm.frame not in frames:
        raise InputError(f"{where}: field 'palm' names frame {hand.palm.frame!r}, which robot "
                         f"{scene.robot.name!r} does not have; its links and frames: {frames}")
    links = sorted(plant.get_body(b).name() for b in plant.GetBodyIndices(scene.robot_instance))
    usable = links if contact_link_names is None else sorted(contact_link_names)
    for key in ("collision_link_names", "clear_link_names"):
        unknown = sorted(set(getattr(hand, key) or ()) - set(usable))
        if unknown:
            raise InputError(f"{where}: field {key!r} names {unknown}, which are not links of robot "
                             f"{scene.robot.name!r} with collision geometry; those are: {usable}")
    named = set(hand.self_collision_ignore) | {b for v in hand.self_collision_ignore.values() for b in v}
    unknown = sorted(named - set(links))
    if unknown:
        raise InputError(f"{where}: field 'self_collision_ignore' names {unknown}, which are not links of "
                         f"robot {scene.robot.name!r}; its links: {links}")
    joints = robot_joints(scene)
    for key in ("pre_grasp_posture", "open_posture"):
        unknown = sorted(set(getattr(hand, key)) - set(joints))
        if unknown:
            raise InputError(f"{where}: field {key!r} names joints {unknown}, which robot "
                             f"{scene.robot.name!r} does not have; its joints: {joints}")


def posture_q(scene, joints: dict[str, float]) -> np.ndarray:
    """The plant's default q with the joints set (clipped into limits, mimic-consistent)."""
    return joint_posture(scene, scene.default_q(), joints)


def _pose_in_root(scene, frame_name: str, q: np.ndarray) -> RigidTransform:
    """X_BF of the robot's frame ``frame_name`` in the root body B at q."""
    plant = scene.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    frame = plant.GetFrameByName(frame_name, scene.robot_instance)
    return frame.CalcPose(context, scene.base_body.body_frame())


def palm_spec(hand: HandDescription, scene) -> PalmSpec:
    """The PalmSpec of ``hand`` on the robot of ``scene`` (names checked: InputError).

    The palm frame's pose in the root body B is taken in the pre-grasp posture (it is fixed to
    its link; a link below a moving joint moves with that joint). face_offset is the palm
    origin's distance along the normal from B's origin; origin_B the origin itself.
    """
    check_hand_names(hand, scene)
    q = posture_q(scene, hand.pre_grasp_posture)
    X_BL = _pose_in_root(scene, hand.palm.frame, q)
    R_BL = X_BL.rotation().matrix()
    normal_B = R_BL @ np.asarray(hand.palm.approach, dtype=float)
    closing_B = R_BL @ np.asarray(hand.palm.closing, dtype=float)
    origin_B = X_BL.multiply(np.asarray(hand.palm.origin, dtype=float))
    half_extents = hand.palm_half_extents or DEFAULT_PALM_HALF_EXTENTS
    palm = PalmSpec(normal_B=normal_B, closing_B=closing_B, face_offset=float(origin_B @ normal_B),
                    half_extents=(float(half_extents[0]), float(half_extents[1])),
                    joints={"close": dict(hand.pre_grasp_posture), "far": dict(hand.open_posture)},
                    origin_B=origin_B, opening=hand.opening)
    palm = dataclasses.replace(palm, grip_B=grip_axis(scene, palm, hand.open_posture))
    if palm.opening is None:
        palm = dataclasses.replace(palm, opening=hand_opening(scene, palm, hand.open_posture))
    return palm


def fingertip_bodies(scene) -> list:
    """The deepest bodies with collision geometry: none below them has any; root excluded.

    A leaf without geometry (the Psyonic hand's ``*_anchor`` frames) hands the role to the
    nearest link above it that has some; a pad welded below a finger link is its fingertip.
    """
    plant = scene.plant
    children: dict = {}
    for j in plant.GetJointIndices(scene.robot_instance):
        joint = plant.get_joint(j)
        children.setdefault(joint.parent_body().index(), []).append(joint.child_body().index())
    with_geometry = {link.body.index() for link in scene.contact_links}

    def geometry_below(index, seen=()) -> bool:
        return any(c in with_geometry or (c not in seen and geometry_below(c, (*seen, index)))
                   for c in children.get(index, ()))

    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(scene.robot_instance)]
    return [b for b in bodies if b.index() in with_geometry and b.index() != scene.base_body.index()
            and not geometry_below(b.index())]


def _tip_positions_B(scene, q: np.ndarray) -> np.ndarray:
    """(K, 3) m: the fingertip bodies' collision-geometry centres in B at q."""
    plant = scene.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    B = scene.base_body.body_frame()
    centres = []
    for body in fingertip_bodies(scene):
        X_BT = body.body_frame().CalcPose(context, B)
        centre_T = np.zeros(3)
        for link in scene.contact_links:
            if link.body.index() == body.index():
                centre_T = link.X_BG.multiply(_mesh_centre(link.mesh_path))
                break
        centres.append(X_BT.multiply(centre_T))
    return np.array(centres, dtype=float).reshape(-1, 3)


def _mesh_centre(path) -> np.ndarray:
    """Centre of a mesh file's bounding box in its own frame, m (zero if it cannot be read)."""
    try:
        lower, upper = load_mesh_bounds(path)
    except ModelError:
        return np.zeros(3)
    return 0.5 * (np.asarray(lower) + np.asarray(upper))


#: m: fingertips spread less than this along an axis do not close along it
_MIN_SPREAD = 1e-3


def grip_axis(scene, palm: PalmSpec, joints: dict[str, float]) -> np.ndarray:
    """(3,) unit in B: the line on which the open fingers close on the object. The closing axis
    when the fingertips spread along it in the given (open) posture; else the lateral axis
    (normal x closing), along which a parallel gripper's two fingers lie when its closing axis is
    given across them (the Panda hand's ``panda_hand_tcp`` +x: the fingers move along its y).
    A hand with an opposed finger keeps its closing axis, even where its side-by-side fingers
    spread wider (our gripper's two fingers against the lone one).
    """
    closing = np.asarray(palm.closing_B, dtype=float)
    tips = _tip_positions_B(scene, posture_q(scene, joints))
    if len(tips) < 2 or np.ptp(tips @ closing) > _MIN_SPREAD:
        return closing
    lateral = np.cross(np.asarray(palm.normal_B, dtype=float), closing)
    return lateral if np.ptp(tips @ lateral) > _MIN_SPREAD else closing


def hand_opening(scene, palm: PalmSpec, joints: dict[str, float]) -> float | None:
    """m: the spread of the fingertips along the grip axis in the given (open) posture.

    The span along palm.grip_B (closing_B when None) of the fingertip bodies' geometry centres,
    centre to centre; None when the hand has fewer than two fingertips or they do not spread
    along it.
    """
    tips = _tip_positions_B(scene, posture_q(scene, joints))
    if len(tips) < 2:
        return None
    axis = palm.closing_B if palm.grip_B is None else palm.grip_B
    along = tips @ np.asarray(axis, dtype=float)
    span = float(along.max() - along.min())
    return span if span > _MIN_SPREAD else None


def _opened_prismatic(scene, joints: dict[str, float]) -> dict[str, float]:
    """joints with each prismatic joint at the limit that spreads the fingertips most (the
    diagonal of their bounding box): a parallel gripper's fingers, often closed at their
    defaults, opened."""
    plant, out = scene.plant, dict(joints)
    lower, upper = scene.joint_limits()

    def spread(values):
        tips = _tip_positions_B(scene, posture_q(scene, values))
        return float(np.linalg.norm(tips.max(axis=0) - tips.min(axis=0))) if len(tips) else 0.0

    for name in joints:
        joint = plant.GetJointByName(name, scene.robot_instance)
        if joint.type_name() != "prismatic":
            continue
        i = joint.position_start()
        limits = [v for v in (lower[i], upper[i]) if np.isfinite(v)]
        best = max([out[name], *limits], key=lambda v: spread({**out, name: v}))
        out[name] = round(float(best), 6)
    return out


def infer_hand_description(scene, name: str | None = None) -> HandDescription:
    """A hand description from the robot's tree alone (docs/hand.md, "Inference").

    Palm link: the root body B. Fingertips: the deepest links with collision geometry. Approach:
    from the centre of B's collision geometry (B's origin without one) toward the centre of the
    fingertips' bounding box. Origin: that centre moved along the approach to the face of B's
    geometry. Closing: the direction across the approach in which the fingertips spread most,
    pointing toward the side with fewer of them (the thumb). Postures: the joints' defaults,
    clipped into their limits, with each prismatic joint at the limit that spreads the
    fingertips most (a parallel gripper opened). ModelError when the robot has no fingertip.
    """
    names = scene.q_names()
    q = scene.default_q()
    defaults = {n: round(float(q[names.index(n)]), 6) for n in robot_joints(scene)}
    defaults = _opened_prismatic(scene, defaults)
    tips = _tip_positions_B(scene, posture_q(scene, defaults))
    if len(tips) == 0:
        raise ModelError(f"robot description {str(scene.robot.description_path)!r}: cannot infer a hand "
                         "description (no collision geometry on any link below the root); write one "
                         "(docs/hand.md) and pass it with --hand")
    base_index = scene.base_body.index()
    root_links = [link for link in scene.contact_links if link.body.index() == base_index]
    if root_links:
        bounds = [load_mesh_bounds(link.mesh_path) for link in root_links]
        corners = np.array([link.X_BG.multiply(np.array([x, y, z]))
                            for link, (lo, hi) in zip(root_links, bounds)
                            for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        centre = 0.5 * (corners.min(axis=0) + corners.max(axis=0))
    else:
        corners, centre = np.zeros((1, 3)), np.zeros(3)
    mean = 0.5 * (tips.min(axis=0) + tips.max(axis=0))  # not biased by two fingers against one
    approach = mean - centre
    if np.linalg.norm(approach) < 1e-6:
        approach = np.array([0.0, 0.0, 1.0])
    approach = approach / np.linalg.norm(approach)
    face = float(np.max((corners - centre) @ approach)) if root_links else 0.0
    origin = centre + face * approach
    across = (tips - mean) - np.outer((tips - mean) @ approach, approach)
    closing = None
    if len(tips) >= 2 and np.linalg.norm(across) > 1e-6:
        _, _, vt = np.linalg.svd(across, full_matrices=False)
        closing = vt[0] - (vt[0] @ approach) * approach
        side = across @ closing
        if np.sum(side > 0) > np.sum(side < 0):  # point toward the side with fewer tips
            closing = -closing
    if closing is None or np.linalg.norm(closing) < 1e-6:
        helper = np.eye(3)[int(np.argmin(np.abs(approach)))]
        closing = np.cross(approach, helper)
    closing = closing / np.linalg.norm(closing)
    palm = PalmFrame(frame=scene.base_body.name(), origin=tuple(round(float(v), 6) for v in origin),
                     approach=tuple(round(float(v), 6) for v in approach),
                     closing=tuple(round(float(v), 6) for v in closing))
    if root_links:
        lateral = np.cross(approach, closing)
        half = (float(np.ptp(corners @ lateral)) / 2, float(np.ptp(corners @ closing)) / 2)
        half_extents = tuple(round(max(h, 1e-3), 4) for h in half)
    else:
        half_extents = None
    hand = HandDescription(palm=palm, name=name or scene.robot.name, palm_half_extents=half_extents,
                           pre_grasp_posture=defaults, open_posture=dict(defaults))
    spec = palm_spec(hand, scene)
    if spec.opening is not None:
        hand = dataclasses.replace(hand, opening=round(float(spec.opening), 4))
    logger.info("inferred hand description of %s: palm on %s, %d fingertips", scene.robot.name,
                palm.frame, len(tips))
    return hand
