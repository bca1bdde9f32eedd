"""A MuJoCo model of a HoldScene: the robot from its URDF, welded and PD-held, and the object.

How the scene becomes a model (mujoco_engine.py simulates it):

- Robot: MuJoCo compiles the URDF itself (joints, limits, inertias, mimic tags as joint
  equalities). A temporary copy gets a ``<mujoco><compiler .../></mujoco>`` element that keeps
  every link a body (``fusestatic="false"``: a contact names its link, and the root must not melt
  into the world), drops visual geometry and reads the meshes from the URDF's folder. The root
  link is placed at the base pose with no joint (welded). Each link's collision mesh is used as
  MuJoCo always uses a mesh geom: as its convex hull (our links' collision meshes are convex).
  Every robot body gets ``gravcomp=1`` (robot gravity off). Each hinge or slide joint gets a
  position actuator (kp = joint_stiffness, kv = joint_damping) aimed at q; joint limits are
  switched off (the PD holds q; q is within limits anyway).
- Object: a free body at X_WO with the scene's mass, centre of mass and inertia; its collision
  geometry is its convex pieces, as mujoco_pieces.py chooses them: the mesh itself when convex,
  CoACD pieces or surface prisms otherwise.
- Contact: robot-object pairs only (contype/conaffinity bits), and only for robot geoms within
  contact_link_distance_m of the object at the start; friction mu (sliding), the contact
  parameters of MujocoSettings.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.physics.coacd_pieces import ConvexPieces
from sipcc_drake.physics.mujoco_pieces import object_pieces, pieces_note, resolved_pieces
from sipcc_drake.physics.mujoco_settings import MujocoSettings
from sipcc_drake.physics.scene import HoldScene
from sipcc_drake.physics.settings import HoldSettings
from sipcc_drake.physics.urdf import read_urdf

logger = logging.getLogger(__name__)

#: Name of the object's body (and prefix of its meshes and geoms) in the MuJoCo model.
OBJECT_BODY = "sipcc_object"

# Collision bits: robot geoms have contype ROBOT_BIT and no affinity, object geoms affinity
# ROBOT_BIT and no type, so robot-object pairs collide and robot-robot pairs never do.
_ROBOT_BIT = 1


@dataclass
class MujocoHoldModel:
    """A compiled MuJoCo model of a HoldScene, with the indices the engine needs.

    model: the mujoco.MjModel. qpos_start: (nq,) the scene's configuration (q, object at X_WO).
    object_body: body id of the object; object_qpos, object_dofs: its free joint's addresses
    (7 qpos from object_qpos, 6 dofs from object_dofs). robot_dofs: (n,) dof ids of the robot.
    actuator_targets: (nu,) the q each position actuator holds. link_bodies: {link name: body id}.
    pieces: the object's convex pieces. notes: facts about the model for the result's notes.
    xml: the model as MJCF (for inspection: mujoco.MjModel.from_xml_string(xml) rebuilds it).
    """

    model: object
    qpos_start: np.ndarray
    object_body: int
    object_qpos: int
    object_dofs: int
    robot_dofs: np.ndarray
    actuator_targets: np.ndarray
    link_bodies: dict[str, int]
    pieces: ConvexPieces
    notes: list[str] = field(default_factory=list)
    xml: str = ""


def build_hold_model(scene: HoldScene, settings: HoldSettings, mujoco_settings: MujocoSettings,
                     *, cache_dir: str | Path | None = None) -> MujocoHoldModel:
    """Compile the MuJoCo model of scene (see the module docstring); ModelError if MuJoCo refuses it."""
    import mujoco

    notes: list[str] = []
    robot = scene.robot
    if robot is not None:
        spec, collision_origins = _robot_spec(robot.urdf)
    else:
        spec, collision_origins = mujoco.MjSpec(), {}
    _set_options(spec, scene, settings, mujoco_settings, notes)
    contact = _contact_parameters(settings, mujoco_settings, scene.friction)

    robot_bodies = [b for b in spec.bodies if b.name != "world"]
    if robot is not None:
        roots = list(spec.worldbody.bodies)
        if len(roots) != 1:
            raise ModelError(f"{robot.urdf}: expected one root link, MuJoCo found {[b.name for b in roots]}")
        roots[0].pos = robot.X_WBase[:3, 3]
        roots[0].quat = _quaternion_wxyz(robot.X_WBase[:3, :3])
        for body in robot_bodies:
            body.gravcomp = 1.0
        for geom in spec.geoms:
            _set_contact(geom, contact, contype=_ROBOT_BIT, conaffinity=0)
        unknown = sorted(set(robot.joint_positions) - {j.name for j in spec.joints})
        if unknown:
            raise InputError(f"{scene.source}: q names joints the URDF {robot.urdf} does not have: {unknown}")
        for joint in spec.joints:
            joint.armature = joint.armature + mujoco_settings.joint_armature
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            actuator = spec.add_actuator(name=f"hold_{joint.name}", target=joint.name,
                                         trntype=mujoco.mjtTrn.mjTRN_JOINT)
            actuator.set_to_position(kp=settings.joint_stiffness, kv=settings.joint_damping)
            actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE

    mujoco_settings = resolved_pieces(scene, mujoco_settings)
    pieces = object_pieces(scene, mujoco_settings, cache_dir=cache_dir)
    _add_object(spec, scene, pieces, contact)
    notes.append(pieces_note(scene.object.name, pieces, mujoco_settings))
    try:
        model = spec.compile()
    except Exception as e:  # mujoco raises ValueError with the compiler's message
        raise ModelError(f"MuJoCo cannot compile the hold scene of {scene.source}: {e}") from e
    xml = _to_xml(spec)

    object_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    object_joint = model.body_jntadr[object_body]
    object_qpos = int(model.jnt_qposadr[object_joint])
    object_dofs = int(model.jnt_dofadr[object_joint])
    robot_dofs = np.array([i for i in range(model.nv) if not object_dofs <= i < object_dofs + 6], dtype=int)

    qpos_start = model.qpos0.copy()
    qpos_start[object_qpos:object_qpos + 3] = scene.object.X_WO[:3, 3]
    qpos_start[object_qpos + 3:object_qpos + 7] = _quaternion_wxyz(scene.object.X_WO[:3, :3])
    targets = np.zeros(model.nu)
    link_bodies: dict[str, int] = {}
    if robot is not None:
        for j in range(model.njnt):
            if j == object_joint:
                continue
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            qpos_start[model.jnt_qposadr[j]] = robot.joint_positions.get(name, 0.0)
        for a in range(model.nu):
            targets[a] = qpos_start[model.jnt_qposadr[model.actuator_trnid[a, 0]]]
        link_bodies = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b): b
                       for b in range(1, model.nbody) if b != object_body}
        missing = sorted({c.link for c in robot.contacts} - set(link_bodies))
        if missing:
            raise InputError(f"{scene.source}: contacts name links the URDF {robot.urdf} does not have: "
                             f"{missing}")
        _check_kinematics(model, qpos_start, robot, link_bodies, collision_origins, notes)
        _keep_near_contact_geoms(model, qpos_start, object_body, settings.contact_link_distance_m, notes)
        notes.append(f"robot {robot.urdf.name}: URDF compiled by MuJoCo, {model.nu} joints held by position "
                     f"actuators (kp {settings.joint_stiffness:g}, kv {settings.joint_damping:g}), "
                     "base welded, gravity compensated (gravcomp), joint limits off")
    return MujocoHoldModel(model, qpos_start, object_body, object_qpos, object_dofs, robot_dofs, targets,
                           link_bodies, pieces, notes, xml)


def _robot_spec(urdf: Path):
    """(MjSpec of the URDF with our compiler element, {link: X_BL of its first collision})."""
    import mujoco

    urdf = Path(urdf)
    tree = read_urdf(urdf)
    root = tree.getroot()
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith("package://"):
            raise ModelError(f"{urdf}: mesh {filename}: package:// paths are not resolved by the MuJoCo "
                             "engine; give meshes relative to the URDF or absolute")
    for old in root.findall("mujoco"):
        root.remove(old)
    extension = ET.Element("mujoco")
    ET.SubElement(extension, "compiler", fusestatic="false", discardvisual="true", strippath="false",
                  meshdir=str(urdf.parent.resolve()) + "/", balanceinertia="true")
    root.insert(0, extension)
    collision_origins = {}  # link name -> [X_BG of each of its collision geometries]
    for link in root.iter("link"):
        origins = [_urdf_origin(c.find("origin")) for c in link.findall("collision")]
        if origins:
            collision_origins[link.get("name")] = origins
    text = ET.tostring(root, encoding="unicode")
    try:
        spec = mujoco.MjSpec.from_string(text)
    except Exception as e:
        raise ModelError(f"{urdf}: MuJoCo cannot parse the URDF: {e}") from e
    return spec, collision_origins


def _set_options(spec, scene: HoldScene, settings: HoldSettings, ms: MujocoSettings,
                 notes: list[str]) -> None:
    import mujoco

    option = spec.option
    option.timestep = settings.time_step_s
    option.gravity = np.asarray(scene.gravity_W, dtype=float)
    integrators = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                   "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                   "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
    if hasattr(mujoco.mjtIntegrator, "mjINT_DISCRETE"):  # MuJoCo >= 3.13: implicit in stiffness too
        integrators["discrete"] = mujoco.mjtIntegrator.mjINT_DISCRETE
    cones = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
    integrator = ms.integrator.lower()
    if integrator == "discrete" and integrator not in integrators:
        notes.append(f"mujoco {mujoco.__version__} has no discrete integrator (3.13+): implicitfast instead")
        integrator = "implicitfast"
    if integrator not in integrators:
        raise InputError(f"mujoco integrator {ms.integrator!r}: accepted {sorted(integrators)}")
    if ms.friction_cone not in cones:
        raise InputError(f"mujoco friction_cone {ms.friction_cone!r}: accepted {sorted(cones)}")
    if ms.condim not in (3, 4):
        raise InputError(f"mujoco condim {ms.condim}: accepted 3 or 4")
    option.integrator = integrators[integrator]
    option.cone = cones[ms.friction_cone]
    option.impratio = ms.impratio
    option.iterations = ms.solver_iterations
    option.tolerance = ms.solver_tolerance
    option.noslip_iterations = ms.noslip_iterations
    if not ms.multiccd:
        option.disableflags |= mujoco.mjtDisableBit.mjDSBL_MULTICCD
    spec.compiler.autolimits = True
    notes.append(f"mujoco {mujoco.__version__}: step {settings.time_step_s:g} s, {integrator} integrator, "
                 f"{ms.friction_cone} cone, impratio {ms.impratio:g}, condim {ms.condim}, "
                 f"multiccd {'on' if ms.multiccd else 'off'}, noslip {ms.noslip_iterations}")


def _contact_parameters(settings: HoldSettings, ms: MujocoSettings, mu: float) -> dict:
    time_constant = max(ms.contact_time_constant_s, 2.0 * settings.time_step_s)
    return {
        "friction": [mu, ms.torsional_friction_m if ms.condim >= 4 else 0.0, 0.0],
        "condim": ms.condim,
        "solref": [time_constant, ms.contact_damping_ratio],
        "solimp": list(ms.contact_solimp),
    }


def _set_contact(geom, contact: dict, *, contype: int, conaffinity: int) -> None:
    geom.contype = contype
    geom.conaffinity = conaffinity
    geom.friction = contact["friction"]
    geom.condim = contact["condim"]
    geom.solref = contact["solref"]
    geom.solimp = contact["solimp"]
    geom.margin = 0.0
    geom.gap = 0.0


def _add_object(spec, scene: HoldScene, pieces: ConvexPieces, contact: dict) -> None:
    import mujoco

    obj = scene.object
    body = spec.worldbody.add_body(name=OBJECT_BODY, pos=obj.X_WO[:3, 3],
                                   quat=_quaternion_wxyz(obj.X_WO[:3, :3]))
    body.add_freejoint(name=f"{OBJECT_BODY}_free")
    body.explicitinertial = True
    body.mass = obj.mass
    body.ipos = np.asarray(obj.com_O, dtype=float)
    inertia = np.asarray(obj.inertia_com_O, dtype=float)
    body.fullinertia = inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]  # xx yy zz xy xz yz
    for k, (vertices, faces) in enumerate(pieces.pieces):
        name = f"{OBJECT_BODY}_piece{k}"
        mesh = spec.add_mesh(name=name)
        mesh.uservert = np.asarray(vertices, dtype=float).ravel().tolist()
        mesh.userface = np.asarray(faces, dtype=np.int64).ravel().tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name)
        geom.density = 0.0  # the body's inertia is explicit; the pieces carry no mass
        _set_contact(geom, contact, contype=0, conaffinity=_ROBOT_BIT)


def _keep_near_contact_geoms(model, qpos, object_body: int, distance: float, notes: list[str]) -> None:
    """Contact only between geoms that are within distance of each other at qpos.

    A robot geom farther than distance from every object geom loses its contype; an object geom
    whose bounding sphere is farther than distance from every kept robot geom's loses its
    conaffinity (with thousands of object pieces, that keeps MuJoCo's collision work small). Both
    could touch only after the object moved by about distance: a failed hold by then.
    """
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    object_geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] == object_body], dtype=int)
    robot_geoms = [g for g in range(model.ngeom)
                   if model.geom_bodyid[g] != object_body and model.geom_contype[g]]
    centres = data.geom_xpos[object_geoms]
    radii = model.geom_rbound[object_geoms]
    near_object = np.zeros(len(object_geoms), dtype=bool)
    kept_bodies, all_bodies = set(), set()
    for g in robot_geoms:
        body = int(model.geom_bodyid[g])
        all_bodies.add(body)
        gaps = np.linalg.norm(centres - data.geom_xpos[g], axis=1) - radii - model.geom_rbound[g]
        candidates = np.flatnonzero(gaps < distance)
        candidates = candidates[np.argsort(gaps[candidates])]
        if any(mujoco.mj_geomDistance(model, data, g, int(object_geoms[k]), distance, None) < distance
               for k in candidates):
            kept_bodies.add(body)
            near_object[candidates] = True
        else:
            model.geom_contype[g] = 0
    model.geom_conaffinity[object_geoms[~near_object]] = 0
    notes.append(f"{len(kept_bodies)} of {len(all_bodies)} links given contact geometry "
                 f"(within {distance * 1e3:g} mm of the object at the start)"
                 + (f"; {int(near_object.sum())} of {len(object_geoms)} object pieces near them"
                    if len(object_geoms) > 1 else ""))


def _check_kinematics(model, qpos, robot, link_bodies: dict[str, int], collision_origins: dict,
                      notes: list[str]) -> None:
    """Compare MuJoCo's link poses at q with the scene's X_WG (the solver's own kinematics)."""
    import mujoco

    if not robot.links:
        return
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    worst_m, worst_deg, worst_link = 0.0, 0.0, ""
    for link in robot.links:
        body = link_bodies.get(link.name)
        if body is None:
            raise InputError(f"links: {link.name!r} is not a link of {robot.urdf}")
        X_WB = np.eye(4)
        X_WB[:3, :3] = data.xmat[body].reshape(3, 3)
        X_WB[:3, 3] = data.xpos[body]
        # a link with several collision geometries (the Panda's fingers): the scene's X_WG is one
        # of them, so the error is that of the closest
        error_m, error_deg = min(
            (_pose_error(X_WB @ X_BG, link.X_WG) for X_BG in collision_origins.get(link.name, [np.eye(4)])),
            key=lambda e: e[0] + e[1] * 1e-3,
        )
        if error_m + error_deg * 1e-3 > worst_m + worst_deg * 1e-3:
            worst_m, worst_deg, worst_link = error_m, error_deg, link.name
    if worst_m > 1e-5 or worst_deg > 1e-3:
        notes.append(f"WARNING: MuJoCo's link poses at q differ from the result's X_WG (worst {worst_link}: "
                     f"{worst_m * 1e3:.3f} mm, {worst_deg:.3f} deg): the model is not the solver's")
        logger.warning(notes[-1])
    else:
        notes.append(f"link poses at q agree with the result's X_WG ({worst_m:.1e} m, {worst_deg:.1e} deg)")


def _pose_error(X_a: np.ndarray, X_b: np.ndarray) -> tuple[float, float]:
    """(m, deg) between two (4, 4) poses: translation distance and rotation angle."""
    error_m = float(np.linalg.norm(X_a[:3, 3] - X_b[:3, 3]))
    cos = (np.trace(X_a[:3, :3].T @ X_b[:3, :3]) - 1.0) / 2.0
    return error_m, math.degrees(math.acos(min(1.0, max(-1.0, cos))))


def _urdf_origin(origin) -> np.ndarray:
    X = np.eye(4)
    if origin is None:
        return X
    xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    roll, pitch, yaw = (float(v) for v in origin.get("rpy", "0 0 0").split())
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    X[:3, :3] = Rz @ Ry @ Rx
    X[:3, 3] = xyz
    return X


def _quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).ravel())
    return quat


def _to_xml(spec) -> str:
    try:
        return spec.to_xml()
    except Exception as e:  # meshes given as arrays may not serialise in every version
        logger.debug("MjSpec.to_xml failed: %s", e)
        return ""

