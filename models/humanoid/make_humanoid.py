"""Generate models/humanoid/: a HUBO2+-class humanoid URDF and its meshes (outputs are committed).

Run: `.venv/bin/python models/humanoid/make_humanoid.py`.

Sizes follow shared/REFERENCE_FACTS.md (HUBO2+): pelvis-to-torso 0.2 m, torso origin 1.0 m above
the soles, shoulders 0.144 m either side of the torso axis, upper arm 0.16 m, forearm 0.11 m,
wrist to finger bases 0.05 m, phalanges 32 / 22 / 18 mm. Everything else (widths, masses, the
head, the legs' split into thigh 0.30 / shank 0.30 / ankle-to-sole 0.10) is our own estimate for
a 1.4 m, 42 kg robot.

Configuration count (63 with the loader's 6-DoF floating base): the facts list a "torso joint"
and a "waist 1"; on HUBO2+ these are one joint (the waist yaw between pelvis and torso), so it
is counted once here:
    6 base + 1 waist_yaw + 2 neck + 2 x 6 arm + 2 x 5 x 3 finger + 2 x 6 leg = 63.

Frames: z up, x forward (the chest faces +x), y to the robot's left. Root link: pelvis (the
loader attaches its RpyFloatingJoint there). Zero configuration: standing straight, arms
hanging at the sides, palms facing the thighs (medially), fingers straight down, thumbs
pointing forward-down in the palm plane. Right-side joints are the mirror images (through the
x-z plane) of the left ones, with mirrored axes, so a joint value means the same motion on both
sides (e.g. positive shoulder roll is abduction on both sides).

Every link has a convex, watertight, outward-wound collision mesh (convex hull of balls:
capsules, rounded boxes, an ellipsoid) and a finer visual mesh of the same shape, authored in
the link frame (identity origin). Left/right mirror links share mesh files: every shape is
symmetric under y -> -y in its link frame. Inertias: uniform density over the collision mesh,
scaled to the link mass.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
MESH_DIR = HERE / "meshes"
URDF_PATH = HERE / "humanoid.urdf"

# ----------------------------------------------------------------------------------------
# Dimensions (metres). Facts first, then our estimates.
PELVIS_TO_TORSO = 0.20  # fact: pelvis origin to waist joint / torso origin
TORSO_ABOVE_SOLE = 1.00  # fact: torso origin above the soles in the zero configuration
SHOULDER_Y = 0.144  # fact: shoulder joints either side of the torso axis
UPPER_ARM = 0.16  # fact: shoulder to elbow
FOREARM = 0.11  # fact: elbow to wrist
HAND_TO_FINGER_BASE = 0.05  # fact: wrist to the finger base (MCP) joints
PHALANX = (0.032, 0.022, 0.018)  # facts: 32 and 22 mm; the third (distal) is our estimate

SHOULDER_Z = 0.16  # shoulder joints above the torso origin
NECK_Z = 0.20  # neck yaw joint above the torso origin
NECK_LENGTH = 0.04  # neck yaw to neck pitch
HIP_Y = 0.0885  # hip joints either side of the pelvis axis
HIP_YAW_Z = -0.05  # hip yaw joint below the pelvis origin
HIP_YAW_TO_ROLL = 0.05  # hip yaw joint above the (coincident) hip roll / pitch axes
THIGH = 0.30  # hip pitch to knee
SHANK = 0.30  # knee to ankle
ANKLE_TO_SOLE = TORSO_ABOVE_SOLE - PELVIS_TO_TORSO + HIP_YAW_Z - HIP_YAW_TO_ROLL - THIGH - SHANK  # 0.10

# Torso: rounded box around the torso origin (half widths), chest faces +x.
TORSO_LO = np.array([-0.085, -0.100, -0.100])
TORSO_HI = np.array([0.090, 0.100, 0.195])
PELVIS_LO = np.array([-0.075, -0.105, -0.090])
PELVIS_HI = np.array([0.075, 0.105, 0.060])

# Hand (left palm frame: origin on the wrist pitch axis, palm along -z, palm face toward -y).
PALM_HALF_X, PALM_HALF_Y = 0.036, 0.014
PALM_Z_TOP, PALM_Z_BOTTOM = -0.006, -0.056
FINGER_X = {"index": 0.027, "middle": 0.009, "ring": -0.009, "little": -0.027}
FINGER_RADII = (0.0075, 0.0070, 0.0065)
THUMB_BASE = np.array([0.036, -0.006, -0.024])
THUMB_TILT = math.radians(45.0)  # thumb points forward-down at 45 degrees in the palm plane
THUMB_RADII = (0.0085, 0.0080, 0.0075)

# Masses (kg): about 42 kg in all (HUBO2+ is about 43 kg).
MASSES = {
    "pelvis": 5.0, "torso": 10.0, "neck": 0.3, "head": 1.5,
    "shoulder_pitch_link": 0.6, "shoulder_roll_link": 0.4, "upper_arm": 1.2, "forearm": 0.7,
    "wrist": 0.2, "palm": 0.3, "proximal": 0.020, "middle": 0.012, "distal": 0.008,
    "hip_yaw_link": 0.8, "hip_roll_link": 1.0, "thigh": 3.5, "shank": 2.2, "ankle_link": 0.4, "foot": 1.2,
}

COLORS = {"body": "0.85 0.85 0.88 1", "limb": "0.55 0.58 0.65 1", "joint": "0.3 0.3 0.35 1",
          "hand": "0.2 0.2 0.22 1", "head": "0.9 0.9 0.92 1"}

# Joint limits (radians), efforts (N m) and speeds (rad/s). Signs as seen on the left side
# (the right side has mirrored axes, so the same numbers mean the mirrored motion).
LIMITS = {
    # waist: yaw of the torso on the pelvis.
    "waist_yaw": (-1.6, 1.6, 100, 3),
    # neck: positive yaw turns the face to the robot's left; positive pitch looks down.
    "neck_yaw": (-1.3, 1.3, 10, 3), "neck_pitch": (-0.6, 0.9, 10, 3),
    # shoulder pitch: negative raises the arm forward (to -pi: straight up and over).
    "shoulder_pitch": (-math.pi, math.pi / 2, 60, 3),
    # shoulder roll: positive is abduction (arm out to the side); negative crosses inward.
    "shoulder_roll": (-0.6, 2.0, 60, 3),
    # shoulder yaw: about the upper arm; positive turns a bent forearm outward.
    "shoulder_yaw": (-1.6, 1.6, 40, 3),
    # elbow: negative flexes the forearm forward.
    "elbow_pitch": (-2.6, 0.0, 40, 3),
    # wrist yaw: about the forearm; positive turns the palm to face forward.
    "wrist_yaw": (-2.0, 2.0, 10, 3),
    # wrist pitch: positive flexes the palm toward its face (axis along x at zero).
    "wrist_pitch": (-1.4, 1.4, 10, 3),
    # fingers: 0 = straight; positive flexion curls toward the palm face.
    "flexion": (0.0, 1.6, 2, 3),
    # thumb opposition: about the palm's long axis; positive swings the thumb in front of the palm face.
    "thumb_opposition": (0.0, 1.6, 2, 3),
    # legs: hip yaw positive turns the toes outward; hip roll positive is abduction.
    "hip_yaw": (-0.8, 0.8, 100, 3), "hip_roll": (-0.5, 0.5, 150, 3),
    # hip pitch negative swings the thigh forward; knee positive flexes (shank backward).
    "hip_pitch": (-1.8, 0.8, 200, 3), "knee_pitch": (0.0, 2.6, 200, 3),
    # ankle pitch positive: toes down; ankle roll positive: the sole tilts to face outward.
    "ankle_pitch": (-1.3, 1.0, 150, 3), "ankle_roll": (-0.6, 0.6, 100, 3),
}

FINGERS = ("thumb", "index", "middle", "ring", "little")
PHALANX_NAMES = ("proximal", "middle", "distal")


# ----------------------------------------------------------------------------------------
# Meshes (all symmetric under y -> -y in their own frame)


def _directions(subdivisions: int) -> np.ndarray:
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0).vertices


def hull_of_balls(centers, radius: float, subdivisions: int) -> trimesh.Trimesh:
    """Convex hull of equal balls at centers (K, 3): a rounded convex solid, outward-wound."""
    pts = (np.asarray(centers, float)[:, None, :] + radius * _directions(subdivisions)[None]).reshape(-1, 3)
    hull = trimesh.convex.convex_hull(pts)
    hull.fix_normals()
    return hull


def capsule(z0: float, z1: float, radius: float, fine: bool) -> trimesh.Trimesh:
    """Capsule along z between cap centres z0 and z1 (z0 == z1 gives a ball)."""
    return hull_of_balls([[0, 0, z0], [0, 0, z1]], radius, 3 if fine else 2)


def rounded_box(lo, hi, edge: float, fine: bool) -> trimesh.Trimesh:
    """Box [lo, hi] with edges and corners rounded by `edge`."""
    lo = np.asarray(lo, float) + edge
    hi = np.asarray(hi, float) - edge
    corners = [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    return hull_of_balls(corners, edge, 3 if fine else 2)


def ellipsoid(center, radii, fine: bool) -> trimesh.Trimesh:
    """Ellipsoid with semi-axes radii (3,) around center (3,)."""
    m = trimesh.creation.icosphere(subdivisions=3 if fine else 2, radius=1.0)
    v = m.vertices * np.asarray(radii, float) + np.asarray(center, float)
    hull = trimesh.convex.convex_hull(v)
    hull.fix_normals()
    return hull


def torso_shape(fine: bool) -> trimesh.Trimesh:
    """Chest wider and deeper than the belly: hull of an upper and a lower rounded box."""
    edge = 0.04
    upper = rounded_box([TORSO_LO[0], TORSO_LO[1], 0.02], TORSO_HI, edge, fine)
    lower = rounded_box([-0.075, -0.085, TORSO_LO[2]], [0.075, 0.085, 0.06], edge, fine)
    hull = trimesh.convex.convex_hull(np.vstack([upper.vertices, lower.vertices]))
    hull.fix_normals()
    return hull


def palm_shape(fine: bool) -> trimesh.Trimesh:
    """Rounded palm plate from the wrist down to just past the finger bases."""
    return rounded_box([-PALM_HALF_X, -PALM_HALF_Y, PALM_Z_BOTTOM], [PALM_HALF_X, PALM_HALF_Y, PALM_Z_TOP],
                       0.009, fine)


def foot_shape(fine: bool) -> trimesh.Trimesh:
    """Sole plate 0.22 x 0.11 m under the ankle (sole at z = -ANKLE_TO_SOLE) plus an ankle block."""
    plate = rounded_box([-0.075, -0.055, -ANKLE_TO_SOLE], [0.145, 0.055, -ANKLE_TO_SOLE + 0.04], 0.012, fine)
    block = rounded_box([-0.045, -0.04, -ANKLE_TO_SOLE + 0.03], [0.05, 0.04, -0.035], 0.015, fine)
    hull = trimesh.convex.convex_hull(np.vstack([plate.vertices, block.vertices]))
    hull.fix_normals()
    return hull


def shapes(fine: bool) -> dict[str, trimesh.Trimesh]:
    """Mesh per shape name, each in the frame of the links that use it."""
    s = {
        "pelvis": rounded_box(PELVIS_LO, PELVIS_HI, 0.04, fine),
        "torso": torso_shape(fine),
        "neck": capsule(0.0, NECK_LENGTH, 0.028, fine),
        "head": ellipsoid([0.01, 0.0, 0.065], [0.075, 0.065, 0.08], fine),
        "shoulder_pitch_link": capsule(0.0, 0.0, 0.045, fine),
        "shoulder_roll_link": capsule(0.0, 0.0, 0.035, fine),
        "upper_arm": capsule(-0.045, -UPPER_ARM, 0.035, fine),
        "forearm": capsule(0.0, -FOREARM + 0.012, 0.030, fine),
        "wrist": capsule(0.0, 0.0, 0.024, fine),
        "palm": palm_shape(fine),
        "hip_yaw_link": capsule(0.0, -HIP_YAW_TO_ROLL + 0.01, 0.04, fine),
        "hip_roll_link": capsule(0.0, 0.0, 0.047, fine),
        "thigh": capsule(-0.04, -THIGH, 0.05, fine),
        "shank": capsule(-0.02, -SHANK + 0.01, 0.045, fine),
        "ankle_link": capsule(0.0, 0.0, 0.035, fine),
        "foot": foot_shape(fine),
    }
    for i, (length, radius) in enumerate(zip(PHALANX, FINGER_RADII)):
        s[f"finger_{PHALANX_NAMES[i]}"] = capsule(0.0, -length, radius, fine)
    for i, (length, radius) in enumerate(zip(PHALANX, THUMB_RADII)):
        s[f"thumb_{PHALANX_NAMES[i]}"] = capsule(0.0, -length, radius, fine)
    return s


def check_closed(mesh: trimesh.Trimesh, name: str) -> None:
    """Fail loudly if a generated mesh is not closed and outward-wound."""
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        raise RuntimeError(f"humanoid mesh {name}: not watertight / outward-wound (volume {mesh.volume})")


def write_obj(mesh: trimesh.Trimesh, path: Path, note: str) -> None:
    """Write vertices and faces only, with a header naming the generator."""
    check_closed(mesh, path.name)
    lines = [f"# {note}: generated by models/humanoid/make_humanoid.py; metres, link frame",
             f"# {len(mesh.vertices)} vertices, {len(mesh.faces)} faces; closed, outward-wound"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------
# Kinematic tree


@dataclass
class Link:
    """A link: its name, mesh file stem (shared by mirror twins), mass key and colour key."""

    name: str
    shape: str  # mesh file stem
    mass_key: str
    color: str


@dataclass
class Joint:
    """A revolute joint: origin xyz / rpy in the parent frame (m, rad), axis in the child frame."""

    name: str
    parent: str
    child: str
    xyz: tuple
    axis: tuple
    limit_key: str
    rpy: tuple = (0.0, 0.0, 0.0)
    note: str = ""


@dataclass
class Tree:
    """Links and joints in URDF order."""

    links: list = field(default_factory=list)
    joints: list = field(default_factory=list)


def mirror_name(name: str) -> str:
    """Right-side twin of a left-side name ('l_palm' -> 'r_palm'); other names unchanged."""
    return "r_" + name[2:] if name.startswith("l_") else name


def mirror_joint(j: Joint) -> Joint:
    """Mirror through the x-z plane: y -> -y; rpy (r, p, y) -> (-r, p, -y); axis a -> (-ax, ay, -az)."""
    return Joint(mirror_name(j.name), mirror_name(j.parent), mirror_name(j.child),
                 (j.xyz[0], -j.xyz[1], j.xyz[2]), (-j.axis[0], j.axis[1], -j.axis[2]), j.limit_key,
                 (-j.rpy[0], j.rpy[1], -j.rpy[2]), j.note)


def left_arm() -> Tree:
    """Left arm, hand and fingers (parent of the chain: torso)."""
    t = Tree()
    L = t.links.append
    J = t.joints.append
    for name, shape, color in (("shoulder_pitch_link", "shoulder_pitch_link", "joint"),
                               ("shoulder_roll_link", "shoulder_roll_link", "joint"),
                               ("upper_arm", "upper_arm", "limb"), ("forearm", "forearm", "limb"),
                               ("wrist", "wrist", "joint"), ("palm", "palm", "hand")):
        L(Link("l_" + name, shape, shape, color))
    J(Joint("l_shoulder_pitch", "torso", "l_shoulder_pitch_link", (0, SHOULDER_Y, SHOULDER_Z), (0, 1, 0),
            "shoulder_pitch"))
    J(Joint("l_shoulder_roll", "l_shoulder_pitch_link", "l_shoulder_roll_link", (0, 0, 0), (1, 0, 0),
            "shoulder_roll"))
    J(Joint("l_shoulder_yaw", "l_shoulder_roll_link", "l_upper_arm", (0, 0, 0), (0, 0, 1), "shoulder_yaw"))
    J(Joint("l_elbow_pitch", "l_upper_arm", "l_forearm", (0, 0, -UPPER_ARM), (0, 1, 0), "elbow_pitch"))
    J(Joint("l_wrist_yaw", "l_forearm", "l_wrist", (0, 0, -FOREARM), (0, 0, 1), "wrist_yaw"))
    J(Joint("l_wrist_pitch", "l_wrist", "l_palm", (0, 0, 0), (-1, 0, 0), "wrist_pitch"))
    for finger in FINGERS:
        shape_prefix = "thumb" if finger == "thumb" else "finger"
        for ph in PHALANX_NAMES:
            L(Link(f"l_{finger}_{ph}", f"{shape_prefix}_{ph}", ph, "hand"))
        if finger == "thumb":
            # Thumb frame: rotated -45 deg about y so its -z points forward-down in the palm plane.
            # Opposition axis: the palm's -z (long axis) expressed in the thumb frame.
            tilt = -THUMB_TILT
            axis = (-math.sin(THUMB_TILT), 0.0, -math.cos(THUMB_TILT))
            J(Joint("l_thumb_j1", "l_palm", "l_thumb_proximal", tuple(THUMB_BASE), axis, "thumb_opposition",
                    rpy=(0.0, tilt, 0.0), note="opposition about the palm's long axis"))
        else:
            J(Joint(f"l_{finger}_j1", "l_palm", f"l_{finger}_proximal",
                    (FINGER_X[finger], 0.0, -HAND_TO_FINGER_BASE), (-1, 0, 0), "flexion"))
        J(Joint(f"l_{finger}_j2", f"l_{finger}_proximal", f"l_{finger}_middle", (0, 0, -PHALANX[0]),
                (-1, 0, 0), "flexion"))
        J(Joint(f"l_{finger}_j3", f"l_{finger}_middle", f"l_{finger}_distal", (0, 0, -PHALANX[1]), (-1, 0, 0),
                "flexion"))
    return t


def left_leg() -> Tree:
    """Left leg (parent of the chain: pelvis)."""
    t = Tree()
    for name, color in (("hip_yaw_link", "joint"), ("hip_roll_link", "joint"), ("thigh", "limb"),
                        ("shank", "limb"), ("ankle_link", "joint"), ("foot", "body")):
        t.links.append(Link("l_" + name, name, name, color))
    J = t.joints.append
    J(Joint("l_hip_yaw", "pelvis", "l_hip_yaw_link", (0, HIP_Y, HIP_YAW_Z), (0, 0, 1), "hip_yaw"))
    J(Joint("l_hip_roll", "l_hip_yaw_link", "l_hip_roll_link", (0, 0, -HIP_YAW_TO_ROLL), (1, 0, 0),
            "hip_roll"))
    J(Joint("l_hip_pitch", "l_hip_roll_link", "l_thigh", (0, 0, 0), (0, 1, 0), "hip_pitch"))
    J(Joint("l_knee_pitch", "l_thigh", "l_shank", (0, 0, -THIGH), (0, 1, 0), "knee_pitch"))
    J(Joint("l_ankle_pitch", "l_shank", "l_ankle_link", (0, 0, -SHANK), (0, 1, 0), "ankle_pitch"))
    J(Joint("l_ankle_roll", "l_ankle_link", "l_foot", (0, 0, 0), (1, 0, 0), "ankle_roll"))
    return t


def build_tree() -> Tree:
    """Whole robot: pelvis root, torso on the waist, neck and head, both arms, both legs."""
    t = Tree()
    t.links += [Link("pelvis", "pelvis", "pelvis", "body"), Link("torso", "torso", "torso", "body"),
                Link("neck", "neck", "neck", "joint"), Link("head", "head", "head", "head")]
    t.joints += [
        Joint("waist_yaw", "pelvis", "torso", (0, 0, PELVIS_TO_TORSO), (0, 0, 1), "waist_yaw",
              note="the facts' 'torso joint' and 'waist 1' are this one joint"),
        Joint("neck_yaw", "torso", "neck", (0, 0, NECK_Z), (0, 0, 1), "neck_yaw"),
        Joint("neck_pitch", "neck", "head", (0, 0, NECK_LENGTH), (0, 1, 0), "neck_pitch"),
    ]
    for side in (left_arm(), left_leg()):
        t.links += side.links
        t.joints += side.joints
        t.links += [Link(mirror_name(k.name), k.shape, k.mass_key, k.color) for k in side.links]
        t.joints += [mirror_joint(j) for j in side.joints]
    return t


# Pairs that overlap by design and are not joined by a joint (Drake filters joined pairs
# itself). Each group ignores itself, so all pairs among its members are filtered.
def filter_groups() -> dict[str, list[str]]:
    """Collision filter groups: name -> member links (each group ignores itself)."""
    groups = {}
    for s in ("l", "r"):
        # shoulder: the shoulder ball, the roll ball and the top of the upper arm overlap.
        groups[f"{s}_shoulder"] = [f"{s}_shoulder_pitch_link", f"{s}_shoulder_roll_link", f"{s}_upper_arm"]
        # wrist: the end of the forearm, the wrist ball and the top of the palm overlap.
        groups[f"{s}_wrist"] = [f"{s}_forearm", f"{s}_wrist", f"{s}_palm"]
        # hip: the pelvis, the hip yaw and roll blocks and the top of the thigh overlap.
        groups[f"{s}_hip"] = ["pelvis", f"{s}_hip_yaw_link", f"{s}_hip_roll_link", f"{s}_thigh"]
        # ankle: the end of the shank, the ankle block and the foot overlap.
        groups[f"{s}_ankle"] = [f"{s}_shank", f"{s}_ankle_link", f"{s}_foot"]
    # neck: the neck sits on the torso (joined) and under the head (joined); torso-head do not touch.
    return groups


# Links that may touch the held object (the grasp's contact candidates): the torso and every
# arm link from the shoulder down (shoulder and wrist joint housings, upper arm, forearm, palm,
# all 15 phalanges per hand): 1 + 2 x (6 + 15) = 43. The head, neck, pelvis and legs are left
# out: they cannot reach an object held in front of the chest without an arm being in the way.
# (The paper lets 51 links touch; its HUBO2+ model has more, smaller links than ours.)
def contact_links(tree: Tree | None = None) -> list[str]:
    """Names of the links allowed to touch the object, in URDF order."""
    tree = tree or build_tree()
    leg_or_head = ("pelvis", "neck", "head",
                   "hip_yaw_link", "hip_roll_link", "thigh", "shank", "ankle_link", "foot")
    return [k.name for k in tree.links if k.name.removeprefix("l_").removeprefix("r_") not in leg_or_head]


# ----------------------------------------------------------------------------------------
# URDF writing


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def link_xml(link: Link, inertial: tuple[np.ndarray, np.ndarray, float]) -> str:
    """URDF <link> with inertial (com (3,), inertia about com (3, 3), mass), visual and convex collision."""
    com, inertia, mass = inertial
    com = np.where(np.abs(com) < 1e-12, 0.0, com)  # drop round-off on symmetric shapes
    i = np.where(np.abs(inertia) < 1e-12, 0.0, inertia)
    return (f'  <link name="{link.name}">\n'
            f'    <inertial>\n      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>\n'
            f'      <mass value="{mass:.6g}"/>\n'
            f'      <inertia ixx="{i[0, 0]:.6g}" ixy="{i[0, 1]:.6g}" ixz="{i[0, 2]:.6g}" iyy="{i[1, 1]:.6g}" '
            f'iyz="{i[1, 2]:.6g}" izz="{i[2, 2]:.6g}"/>\n    </inertial>\n'
            f'    <visual name="{link.name}_visual">\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
            f'      <geometry><mesh filename="meshes/{link.shape}.obj"/></geometry>\n'
            f'      <material name="{link.color}"><color rgba="{COLORS[link.color]}"/></material>\n'
            f'    </visual>\n'
            f'    <collision name="{link.name}_collision">\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
            f'      <geometry><mesh filename="meshes/{link.shape}_collision.obj">'
            f'<drake:declare_convex/></mesh>'
            f'</geometry>\n    </collision>\n  </link>\n')


def joint_xml(j: Joint) -> str:
    """URDF revolute <joint> with its documented limits."""
    lo, hi, effort, velocity = LIMITS[j.limit_key]
    note = f"    <!-- {j.note} -->\n" if j.note else ""
    return (f'  <joint name="{j.name}" type="revolute">\n{note}'
            f'    <parent link="{j.parent}"/>\n    <child link="{j.child}"/>\n'
            f'    <origin xyz="{_fmt(j.xyz)}" rpy="{_fmt(j.rpy)}"/>\n    <axis xyz="{_fmt(j.axis)}"/>\n'
            f'    <limit lower="{lo:.15g}" upper="{hi:.15g}" effort="{effort:g}" velocity="{velocity:g}"/>\n'
            f'  </joint>\n')


HEADER = """<?xml version="1.0"?>
<!-- HUBO2+-class humanoid, generated by models/humanoid/make_humanoid.py (do not edit by hand).

     Configuration entries: 63 once the loader adds its 6-DoF RpyFloatingJoint on the root link
     (pelvis); this file has {n_joints} revolute joints:
         6 floating base (added by sipcc_drake.models, not in this file)
       + 1 waist_yaw (pelvis -> torso; the facts' "torso joint" and "waist 1" are this one joint)
       + 2 neck (neck_yaw, neck_pitch)
       + 12 arms, 6 per side (shoulder pitch, roll, yaw; elbow pitch; wrist yaw, pitch)
       + 30 fingers, 5 per hand x 3 (thumb j1 = opposition, j2, j3 flexion; other fingers j1..j3 flexion)
       + 12 legs, 6 per side (hip yaw, roll, pitch; knee pitch; ankle pitch, roll)
       = 63.

     Frames: z up, x forward (the chest faces +x), y to the robot's left; metres, radians, kg.
     Zero configuration: standing straight with the soles at z = -0.8 in the pelvis frame (the
     torso origin 1.0 m above the soles), arms hanging at the sides, palms facing the thighs,
     fingers straight down, thumbs forward-down in the palm plane.
     Right-side joints mirror the left ones (mirrored axes): equal values give mirrored poses.
     Sign conventions (both sides): shoulder pitch < 0 raises the arm forward; shoulder roll > 0
     abducts; elbow < 0 flexes; wrist yaw > 0 turns the palm forward; wrist pitch > 0 and finger
     joints > 0 flex toward the palm face; thumb j1 > 0 swings the thumb in front of the palm;
     hip pitch < 0 swings the thigh forward; knee > 0 flexes.
     Collision meshes are convex hulls (declare_convex) in the link frame; links joined by a
     joint are filtered by Drake, the collision filter groups below filter other pairs that
     overlap by design (shoulder, wrist, hip and ankle clusters). -->
<robot name="humanoid" xmlns:drake="http://drake.mit.edu">
"""


def main() -> None:
    """Write the meshes, humanoid.urdf and humanoid.json."""
    MESH_DIR.mkdir(parents=True, exist_ok=True)
    coarse, fine = shapes(False), shapes(True)
    for name in coarse:
        write_obj(coarse[name], MESH_DIR / f"{name}_collision.obj", f"humanoid {name} collision (convex)")
        write_obj(fine[name], MESH_DIR / f"{name}.obj", f"humanoid {name} visual")
    tree = build_tree()
    body = ""
    for link in tree.links:
        mesh = coarse[link.shape].copy()
        mass = MASSES[link.mass_key]
        mesh.density = mass / mesh.volume
        body += link_xml(link, (np.array(mesh.center_mass), np.array(mesh.moment_inertia), mass))
    for j in tree.joints:
        body += joint_xml(j)
    for group, members in filter_groups().items():
        body += f'  <drake:collision_filter_group name="{group}">\n'
        body += "".join(f'    <drake:member link="{m}"/>\n' for m in members)
        body += (f'    <drake:ignored_collision_filter_group name="{group}"/>\n'
                 '  </drake:collision_filter_group>\n')
    URDF_PATH.write_text(HEADER.format(n_joints=len(tree.joints)) + body + "</robot>\n")
    sidecar = {
        "comment": ("Humanoid facts for the loader, generated by models/humanoid/make_humanoid.py. "
                    "contact_links: links allowed to touch the held object (torso and every arm link: "
                    "1 + 2 x (6 + 15)); root_link: where the floating base attaches."),
        "root_link": "pelvis",
        "num_positions_with_floating_base": 6 + len(tree.joints),
        "contact_links": contact_links(tree),
    }
    (HERE / "humanoid.json").write_text(json.dumps(sidecar, indent=2) + "\n")
    print(f"{URDF_PATH.relative_to(HERE.parent.parent)}: {len(tree.links)} links, {len(tree.joints)} joints, "
          f"mass {sum(MASSES[k.mass_key] for k in tree.links):.2f} kg")
    for name in coarse:
        print(f"  {name}: collision {len(coarse[name].faces)} faces, visual {len(fine[name].faces)} faces, "
              f"volume {coarse[name].volume:.3e} m^3")


if __name__ == "__main__":
    main()
