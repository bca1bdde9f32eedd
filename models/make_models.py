"""Generate every mesh and description under models/ (outputs are committed).

Run: `.venv/bin/python models/make_models.py` (or `make models`).

Gripper (models/gripper/): a Robotiq 3-Finger Adaptive Gripper-class hand built from the
sizes in shared/REFERENCE_FACTS.md. Each link gets a convex, watertight, outward-wound
collision mesh (convex hull of rounded shapes) and a finer visual mesh of the same shape, both
authored in the link's own frame. The URDF marks collision meshes <drake:declare_convex/>.

Objects (models/objects/): sphere, wine glass, bowl, big sphere, box. The glass and bowl are
surfaces of revolution of a closed profile that runs from the axis back to the axis, so they
are watertight by construction. Each object gets an OBJ, an SDFormat description with
<inertial> (uniform density, mass from the facts) and a JSON sidecar read by the loader.

Units: metres, kilograms. Frames: see models/README section of the repo README.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
GRIPPER_DIR = HERE / "gripper"
OBJECTS_DIR = HERE / "objects"

# ----------------------------------------------------------------------------------------
# Gripper dimensions (metres), from REFERENCE_FACTS.md where the facts give a number.
PALM_X, PALM_Y, PALM_Z = 0.133, 0.105, 0.130  # palm block; x: thumb direction, z: palm normal
PALM_EDGE_RADIUS = 0.010
PAIR_SPACING = 0.074  # paired fingers b, c: centre-to-centre along y
THUMB_ACROSS = 0.091  # thumb (finger a) to the line of b and c, along x
FINGER_WIDTH = 0.031
KNUCKLE_HEIGHT = 0.016  # knuckle block above the palm face
PROXIMAL_AXIS_HEIGHT = 0.028  # proximal joint axis above the palm face
PROXIMAL_LENGTH = 0.05715  # proximal joint to medial joint
MEDIAL_LENGTH = 0.03894  # medial joint to distal joint
DISTAL_LENGTH = 0.040  # distal joint to the fingertip
EDGE_RADIUS = 0.004  # rounding of link edges

# Joint limits (degrees): 0 = finger straight along the palm normal; positive flexion curls
# the finger toward the opposite side of the palm.
LIMITS_DEG = {
    "scissor": (-17.0, 17.0),
    "proximal": (-35.0, 35.0),
    "medial": (0.0, 90.0),
    "distal": (-25.0, 73.0),
}

# Link masses (kg): about 2.3 kg in all, like the real gripper.
MASSES = {"palm": 1.3, "knuckle": 0.08, "proximal": 0.12, "medial": 0.07, "distal": 0.05}

# Surfaces of revolution: profile spacing (m) and segments around the axis (<= ~20k faces).
PROFILE_SPACING = 0.0045
N_AROUND = 64

COLORS = {"palm": "0.25 0.25 0.28 1", "knuckle": "0.35 0.35 0.38 1", "phalanx": "0.15 0.15 0.15 1",
          "pad": "0.1 0.1 0.1 1"}


# ----------------------------------------------------------------------------------------
# Mesh helpers


def _sphere_directions(subdivisions: int) -> np.ndarray:
    """Unit vectors of an icosphere's vertices: (K, 3)."""
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0).vertices


def _hull_of_balls(centers: np.ndarray, radius: float, subdivisions: int) -> trimesh.Trimesh:
    """Convex hull of balls of one radius at the given centres: a rounded convex solid."""
    directions = _sphere_directions(subdivisions)
    points = (np.asarray(centers)[:, None, :] + radius * directions[None, :, :]).reshape(-1, 3)
    hull = trimesh.convex.convex_hull(points)
    hull.merge_vertices()
    hull.fix_normals()
    return hull


def rounded_box(lo: np.ndarray, hi: np.ndarray, edge_radius: float, subdivisions: int) -> trimesh.Trimesh:
    """Box [lo, hi] (metres) with edges and corners rounded by edge_radius."""
    lo = np.asarray(lo, float) + edge_radius
    hi = np.asarray(hi, float) - edge_radius
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return _hull_of_balls(corners, edge_radius, subdivisions)


def phalanx(length: float, base_radius: float, tip_radius: float, base_width: float, tip_width: float,
            n_ring: int, subdivisions: int,
            pad: tuple[float, float, float, float] | None = None) -> trimesh.Trimesh:
    """Capsule-ended phalanx along +z in its link frame (origin on the joint axis, axis = y).

    Profile in the x-z plane: a circle of base_radius around the joint axis (z = 0) and one of
    tip_radius whose far side is at z = length; width along y tapers from base_width to
    tip_width; edges rounded by EDGE_RADIUS. pad = (z_from, z_to, width, protrusion) adds a flat
    pad on the palmar (+x) side. The result is convex.
    """
    e = EDGE_RADIUS
    centers = []
    angles = np.linspace(0.0, 2.0 * np.pi, n_ring, endpoint=False)
    ends = ((0.0, base_radius, base_width), (length - tip_radius, tip_radius, tip_width))
    for z_center, radius, width in ends:
        for y in (-(width / 2 - e), width / 2 - e):
            for a in angles:
                centers.append([(radius - e) * np.cos(a), y, z_center + (radius - e) * np.sin(a)])
    if pad is not None:
        z_from, z_to, width, protrusion = pad
        x_pad = max(base_radius, tip_radius) + protrusion - e
        for z in (z_from + e, z_to - e):
            for y in (-(width / 2 - e), width / 2 - e):
                centers.append([x_pad, y, z])
    return _hull_of_balls(np.array(centers), e, subdivisions)


def check_closed(mesh: trimesh.Trimesh, name: str) -> None:
    """Fail loudly if a generated mesh is not a closed, outward-wound surface."""
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        raise RuntimeError(f"generated mesh {name} is not watertight/outward-wound "
                           f"(watertight={mesh.is_watertight}, volume={mesh.volume})")


def write_obj(mesh: trimesh.Trimesh, path: Path, name: str) -> None:
    """Write a mesh as OBJ (vertices and faces only), with a header naming the generator."""
    check_closed(mesh, name)
    lines = [f"# {name}: generated by models/make_models.py; metres, own frame",
             f"# {len(mesh.vertices)} vertices, {len(mesh.faces)} faces; closed, outward-wound"]
    lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")


def inertia_of(mesh: trimesh.Trimesh, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass (3,) and inertia about it (3, 3) for uniform density, in the mesh frame."""
    m = mesh.copy()
    m.density = mass / m.volume
    com, inertia = np.array(m.center_mass), np.array(m.moment_inertia)
    com[np.abs(com) < 1e-12] = 0.0  # symmetric shapes: print exact zeros, not round-off
    inertia[np.abs(inertia) < 1e-12 * np.abs(inertia).max()] = 0.0
    return com + 0.0, inertia + 0.0


# ----------------------------------------------------------------------------------------
# Gripper


def gripper_link_meshes() -> dict[str, tuple[trimesh.Trimesh, trimesh.Trimesh]]:
    """(collision, visual) mesh per link kind, each in its link frame."""
    out = {}
    palm_lo = np.array([-PALM_X / 2, -PALM_Y / 2, 0.0])
    palm_hi = np.array([PALM_X / 2, PALM_Y / 2, PALM_Z])
    out["palm"] = (rounded_box(palm_lo, palm_hi, PALM_EDGE_RADIUS, 2),
                   rounded_box(palm_lo, palm_hi, PALM_EDGE_RADIUS, 3))
    half = FINGER_WIDTH / 2
    # Knuckle: a block on the palm face (0.5 mm clear of it), under the proximal joint.
    k_lo, k_hi = np.array([-half, -half, 0.0005]), np.array([half, half, KNUCKLE_HEIGHT])
    out["knuckle"] = (rounded_box(k_lo, k_hi, EDGE_RADIUS, 1), rounded_box(k_lo, k_hi, EDGE_RADIUS, 2))

    def both(**kw):
        return (phalanx(n_ring=20, subdivisions=1, **kw), phalanx(n_ring=36, subdivisions=2, **kw))

    out["proximal"] = both(length=PROXIMAL_LENGTH + 0.012, base_radius=0.012, tip_radius=0.012,
                           base_width=FINGER_WIDTH, tip_width=FINGER_WIDTH)
    out["medial"] = both(length=MEDIAL_LENGTH + 0.011, base_radius=0.011, tip_radius=0.011,
                         base_width=FINGER_WIDTH, tip_width=FINGER_WIDTH)
    out["distal"] = both(length=DISTAL_LENGTH, base_radius=0.010, tip_radius=0.007,
                         base_width=FINGER_WIDTH, tip_width=0.025,
                         pad=(0.008, 0.034, 0.024, 0.0015))
    return out


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _inertial_xml(com, inertia, mass) -> str:
    i = inertia
    return (f'    <inertial>\n      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>\n'
            f'      <mass value="{mass:.6g}"/>\n'
            f'      <inertia ixx="{i[0, 0]:.6g}" ixy="{i[0, 1]:.6g}" ixz="{i[0, 2]:.6g}" iyy="{i[1, 1]:.6g}" '
            f'iyz="{i[1, 2]:.6g}" izz="{i[2, 2]:.6g}"/>\n    </inertial>\n')


def write_gripper() -> None:
    """Write models/gripper/: meshes/*.obj and gripper.urdf (couplings as URDF <mimic> tags)."""
    mesh_dir = GRIPPER_DIR / "meshes"
    mesh_dir.mkdir(parents=True, exist_ok=True)
    meshes = gripper_link_meshes()
    inertials = {}
    for kind, (collision, visual) in meshes.items():
        write_obj(collision, mesh_dir / f"{kind}_collision.obj", f"gripper {kind} collision (convex)")
        write_obj(visual, mesh_dir / f"{kind}_visual.obj", f"gripper {kind} visual")
        inertials[kind] = inertia_of(collision, MASSES[kind])

    def link(name: str, kind: str, color: str) -> str:
        com, inertia = inertials[kind]
        return (f'  <link name="{name}">\n' + _inertial_xml(com, inertia, MASSES[kind]) +
                f'    <visual>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                f'      <geometry><mesh filename="meshes/{kind}_visual.obj"/></geometry>\n'
                f'      <material name="{name}_color"><color rgba="{color}"/></material>\n    </visual>\n'
                f'    <collision>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                f'      <geometry><mesh filename="meshes/{kind}_collision.obj"><drake:declare_convex/></mesh>'
                f'</geometry>\n    </collision>\n  </link>\n')

    def joint(name, kind, parent, child, xyz, rpy=(0, 0, 0), axis=None, limits=None, mimic=None) -> str:
        s = (f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n'
             f'    <child link="{child}"/>\n')
        s += f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>\n'
        if axis is not None:
            s += f'    <axis xyz="{_fmt(axis)}"/>\n'
        if limits is not None:
            lo, hi = (math.radians(d) for d in limits)
            s += f'    <limit lower="{lo:.9f}" upper="{hi:.9f}" effort="20" velocity="2"/>\n'
        if mimic is not None:
            s += f'    <mimic joint="{mimic[0]}" multiplier="{mimic[1]:g}" offset="{mimic[2]:g}"/>\n'
        return s + "  </joint>\n"

    # Finger a (thumb) at +x; fingers b (+y) and c (-y) at -x. Each knuckle frame has +x
    # pointing across the palm toward the opposite finger(s), so every finger flexes about its
    # own +y axis and positive flexion curls toward +x of its knuckle frame.
    x_pair, x_thumb = -THUMB_ACROSS / 2, THUMB_ACROSS / 2
    fingers = {
        "a": dict(xyz=(x_thumb, 0.0, PALM_Z), rpy=(0, 0, math.pi), scissor=None),
        "b": dict(xyz=(x_pair, PAIR_SPACING / 2, PALM_Z), rpy=(0, 0, 0), scissor=None),
        "c": dict(xyz=(x_pair, -PAIR_SPACING / 2, PALM_Z), rpy=(0, 0, 0), scissor=("scissor_b", -1.0, 0.0)),
    }
    body = ""
    body += link("palm", "palm", COLORS["palm"])
    for f, spec in fingers.items():
        for kind in ("knuckle", "proximal", "medial", "distal"):
            body += link(f"{f}_{kind}", kind, COLORS["knuckle" if kind == "knuckle" else "phalanx"])
    for f, spec in fingers.items():
        if f == "a":
            body += joint("a_knuckle_weld", "fixed", "palm", "a_knuckle", spec["xyz"], spec["rpy"])
        else:
            body += joint(f"scissor_{f}", "revolute", "palm", f"{f}_knuckle", spec["xyz"], spec["rpy"],
                          axis=(0, 0, 1), limits=LIMITS_DEG["scissor"], mimic=spec["scissor"])
        body += joint(f"{f}_proximal_joint", "revolute", f"{f}_knuckle", f"{f}_proximal",
                      (0, 0, PROXIMAL_AXIS_HEIGHT), axis=(0, 1, 0), limits=LIMITS_DEG["proximal"])
        body += joint(f"{f}_medial_joint", "revolute", f"{f}_proximal", f"{f}_medial",
                      (0, 0, PROXIMAL_LENGTH), axis=(0, 1, 0), limits=LIMITS_DEG["medial"])
        body += joint(f"{f}_distal_joint", "revolute", f"{f}_medial", f"{f}_distal",
                      (0, 0, MEDIAL_LENGTH), axis=(0, 1, 0), limits=LIMITS_DEG["distal"])
    members = "".join(f'    <drake:member link="{n}"/>\n'
                      for n in ("palm", "a_knuckle", "b_knuckle", "c_knuckle"))
    body += ('  <!-- The palm and the three knuckles never touch each other in use. -->\n'
             '  <drake:collision_filter_group name="palm_and_knuckles">\n' + members +
             '    <drake:ignored_collision_filter_group name="palm_and_knuckles"/>\n'
             '  </drake:collision_filter_group>\n')
    header = ('<?xml version="1.0"?>\n'
              '<!-- Robotiq 3-Finger Adaptive Gripper-class hand, generated by models/make_models.py.\n'
              '     Palm frame: origin at the wrist centre, +z out of the palm face (face at z = 0.130),\n'
              '     +x toward the thumb (finger a); fingers b (+y) and c (-y) are the paired fingers.\n'
              '     Joint angle 0 = finger straight along +z; positive flexion curls toward the\n'
              '     opposite side. scissor_c mimics scissor_b with multiplier -1 (symmetric spread).\n'
              '     No floating base here: the loader adds one. -->\n'
              '<robot name="gripper" xmlns:drake="http://drake.mit.edu">\n')
    (GRIPPER_DIR / "gripper.urdf").write_text(header + body + "</robot>\n")


# ----------------------------------------------------------------------------------------
# Objects


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Resample a polyline (N, 2) to about uniform arc-length spacing, keeping both ends."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(math.ceil(s[-1] / spacing)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1)


def inward_offset(curve: np.ndarray, thickness: float) -> np.ndarray:
    """Offset a wall's outer (r, z) curve, traced from the axis out to the rim, into the wall."""
    tangent = np.gradient(curve, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    # The curve goes outward and up; the material lies on the left of it (toward the axis / up).
    normal_in = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    return curve + thickness * normal_in


def rim_arc(outer_top: np.ndarray, inner_top: np.ndarray, n: int) -> np.ndarray:
    """Semicircle over the top of a wall from its outer to its inner top point (ends excluded)."""
    centre = 0.5 * (outer_top + inner_top)
    radius = 0.5 * np.linalg.norm(outer_top - inner_top)
    a0 = math.atan2(*(outer_top - centre)[::-1])
    angles = a0 + np.linspace(0.0, np.pi, n + 2)[1:-1]
    return centre + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def revolve(profile: np.ndarray, n_theta: int) -> trimesh.Trimesh:
    """Revolve a closed (r, z) profile about z; first and last points lie on the axis (r = 0)."""
    assert abs(profile[0, 0]) < 1e-12 and abs(profile[-1, 0]) < 1e-12
    rings = profile[1:-1]
    theta = np.linspace(0.0, 2.0 * np.pi, n_theta, endpoint=False)
    c, s = np.cos(theta), np.sin(theta)
    ring_vertices = np.stack(
        [rings[:, :1] * c, rings[:, :1] * s, np.repeat(rings[:, 1:2], n_theta, 1)], axis=2
    )
    vertices = np.vstack(
        [[0.0, 0.0, profile[0, 1]], ring_vertices.reshape(-1, 3), [0.0, 0.0, profile[-1, 1]]]
    )
    m = len(rings)
    last = len(vertices) - 1

    def vid(i, j):
        return 1 + i * n_theta + (j % n_theta)

    faces = []
    for j in range(n_theta):
        faces.append([0, vid(0, j + 1), vid(0, j)])
        faces.append([last, vid(m - 1, j), vid(m - 1, j + 1)])
        for i in range(m - 1):
            faces.append([vid(i, j), vid(i, j + 1), vid(i + 1, j + 1)])
            faces.append([vid(i, j), vid(i + 1, j + 1), vid(i + 1, j)])
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def wineglass_profile() -> np.ndarray:
    """Closed (r, z) profile of the goblet: foot, stem, bowl; ~0.18 m wide, 0.27 m tall."""
    t = 0.0025  # wall thickness
    r_foot, t_foot, r_stem = 0.055, 0.004, 0.0055
    z_stem0, z_c, a_bowl, r_rim, z_top = 0.014, 0.185, 0.09, 0.082, 0.27
    b_bowl = z_c - 0.085  # ellipse: bottom of the bowl's outside at z = 0.085
    # Outside of the cup, from the axis to the rim: half ellipse up to its widest, then a tulip
    # taper to the rim (the top of the rim's round is at z_top).
    phi = np.linspace(0.0, np.pi / 2, 400)
    lower = np.stack([a_bowl * np.sin(phi), z_c - b_bowl * np.cos(phi)], axis=1)
    z_up = np.linspace(z_c, z_top - t / 2, 200)[1:]
    upper = np.stack([a_bowl - (a_bowl - r_rim) * ((z_up - z_c) / (z_top - t / 2 - z_c)) ** 2, z_up], axis=1)
    cup_outer = resample(np.vstack([lower, upper]), PROFILE_SPACING)
    cup_inner = inward_offset(cup_outer, t)
    cup_inner[0, 0] = 0.0
    stem_top = np.searchsorted(cup_outer[:, 0], r_stem)  # first outside point wider than the stem
    z_join = np.interp(r_stem, cup_outer[: stem_top + 1, 0], cup_outer[: stem_top + 1, 1])
    foot_edge = [[r_foot - t_foot / 2 + t_foot / 2 * math.sin(a), t_foot / 2 - t_foot / 2 * math.cos(a)]
                 for a in np.linspace(0.0, np.pi, 7)]
    profile = ([[0.0, 0.0]]
               + resample(np.array([[0.0, 0.0], [r_foot - t_foot / 2, 0.0]]), 0.006)[1:-1].tolist()
               + foot_edge
               + resample(np.array([[r_foot - t_foot / 2, t_foot], [r_stem + 0.004, 0.010]]),
                          0.006)[1:].tolist()
               + [[r_stem + 0.0015, 0.0125], [r_stem, z_stem0]]
               + resample(np.array([[r_stem, z_stem0], [r_stem, z_join]]), 0.008)[1:-1].tolist()
               + [[r_stem, z_join]]
               + cup_outer[stem_top:].tolist()
               + rim_arc(cup_outer[-1], cup_inner[-1], 5).tolist()
               + cup_inner[::-1].tolist())
    return np.array(profile)


def bowl_profile() -> np.ndarray:
    """Closed (r, z) profile of the open bowl with a foot ring: 0.26 m across, 0.16 m tall."""
    t, height, a_bowl, z_under = 0.003, 0.16, 0.13, 0.008
    r_ring_in, r_ring_out = 0.044, 0.050
    z_c = height - t / 2
    b_bowl = z_c - z_under
    n_exp = 3.0  # superellipse exponent: a flatter bottom than an ellipse
    phi = np.linspace(0.0, np.pi / 2, 800)
    curve = np.stack([a_bowl * np.sin(phi) ** (2 / n_exp), z_c - b_bowl * np.cos(phi) ** (2 / n_exp)], axis=1)
    outer = resample(curve, PROFILE_SPACING)
    inner = inward_offset(outer, t)
    inner[0, 0] = 0.0
    z_at = lambda r: float(np.interp(r, outer[:, 0], outer[:, 1]))  # noqa: E731
    ring_r = 0.5 * (r_ring_out - r_ring_in)
    ring_mid = 0.5 * (r_ring_out + r_ring_in)
    ring_bottom = [[ring_mid - ring_r * math.cos(a), ring_r - ring_r * math.sin(a)]
                   for a in np.linspace(0.0, np.pi, 7)]
    under = outer[outer[:, 0] < r_ring_in]
    over = outer[outer[:, 0] > r_ring_out]
    profile = (under.tolist() + [[r_ring_in, z_at(r_ring_in)]]
               + ring_bottom
               + [[r_ring_out, z_at(r_ring_out)]] + over.tolist()
               + rim_arc(outer[-1], inner[-1], 5).tolist()
               + inner[::-1].tolist())
    return np.array(profile)


def write_object(name: str, mesh: trimesh.Trimesh, mass: float, note: str) -> None:
    """Write <name>.obj, <name>.sdf (with inertial) and <name>.json under models/objects/."""
    OBJECTS_DIR.mkdir(parents=True, exist_ok=True)
    write_obj(mesh, OBJECTS_DIR / f"{name}.obj", f"object {name}")
    com, inertia = inertia_of(mesh, mass)
    i = inertia
    sdf = (f'<?xml version="1.0"?>\n<!-- {note}; generated by models/make_models.py -->\n'
           f'<sdf version="1.7">\n  <model name="{name}">\n    <link name="{name}">\n'
           f'      <inertial>\n        <pose>{_fmt(com)} 0 0 0</pose>\n        <mass>{mass:.6g}</mass>\n'
           f'        <inertia><ixx>{i[0, 0]:.6g}</ixx><ixy>{i[0, 1]:.6g}</ixy><ixz>{i[0, 2]:.6g}</ixz>'
           f'<iyy>{i[1, 1]:.6g}</iyy><iyz>{i[1, 2]:.6g}</iyz><izz>{i[2, 2]:.6g}</izz></inertia>\n'
           f'      </inertial>\n'
           f'      <visual name="visual">\n        <geometry><mesh><uri>{name}.obj</uri></mesh></geometry>\n'
           f'      </visual>\n'
           f'      <collision name="collision">\n'
           f'        <geometry><mesh><uri>{name}.obj</uri></mesh></geometry>\n'
           f'        <surface><friction><ode><mu>0.7</mu><mu2>0.7</mu2></ode></friction></surface>\n'
           f'      </collision>\n    </link>\n  </model>\n</sdf>\n')
    (OBJECTS_DIR / f"{name}.sdf").write_text(sdf)
    sidecar = {"name": name, "note": note, "mass": mass, "com": [round(float(c), 9) for c in com],
               "friction": 0.7, "mesh": f"{name}.obj", "description": f"{name}.sdf"}
    (OBJECTS_DIR / f"{name}.json").write_text(json.dumps(sidecar, indent=2) + "\n")


def write_objects() -> None:
    """Write the four objects of the paper's experiments and a plain box (issue 15)."""
    write_object("sphere", trimesh.creation.icosphere(subdivisions=4, radius=0.063), 1.0,
                 "sphere, radius 0.063 m, 1 kg; origin at the centre")
    write_object("big_sphere", trimesh.creation.icosphere(subdivisions=4, radius=0.15), 1.0,
                 "sphere, radius 0.15 m, 1 kg (humanoid case); origin at the centre")
    write_object("wineglass", revolve(wineglass_profile(), N_AROUND), 0.1,
                 "thin-walled goblet (bowl, stem, foot), 0.18 m wide, 0.27 m tall, 0.1 kg; "
                 "z up, origin at the bottom centre of the foot")
    write_object("bowl", revolve(bowl_profile(), N_AROUND), 0.1,
                 "open thin-walled bowl with a foot ring, 0.26 m across, 0.16 m tall, 0.1 kg; "
                 "z up, origin at the bottom centre of the foot ring")
    write_object("box", trimesh.creation.box(extents=(0.06, 0.16, 0.21)), 0.3,
                 "plain box 0.06 x 0.16 x 0.21 m (x, y, z), 0.3 kg; origin at the centre")


if __name__ == "__main__":
    write_gripper()
    write_objects()
    for path in sorted(list(GRIPPER_DIR.glob("meshes/*.obj")) + list(OBJECTS_DIR.glob("*.obj"))):
        m = trimesh.load(path, force="mesh")
        print(f"{path.relative_to(HERE)}: {len(m.faces)} faces, extents {np.round(m.extents, 4)}, "
              f"volume {m.volume:.3e} m^3, watertight {m.is_watertight}")
