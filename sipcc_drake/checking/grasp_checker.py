"""Independent checker for sipcc-grasp JSON results (schema_version 1).

Recomputes, from the JSON alone and with only numpy, scipy and trimesh (nothing from
sipcc_drake), whether a reported grasp is physically what it claims to be:

(a) force and torque balance about the object's centre of mass: the paper's L1 residual
    under 1e-2, and beside it the force residual under 1e-3 m g and the torque residual under
    1e-3 m g L (L the diagonal of the object mesh's bounding box), so that a light object's
    weight cannot hide inside the absolute tolerance; at least one contact carries force;
(b) every contact force inside the true Coulomb cone (the solver uses an inscribed pyramid,
    so the cone must hold);
(c) every force-carrying contact point lies within 0.2 mm of its link's mesh (exact distance;
    a body with several collision meshes counts the nearest) and on the object's mesh, the
    reported ``distance`` agrees, and the complementarity gap on exact distances is at most
    2e-4 m times the total normal force;
(d) L1 over links of the maximum depth of object surface points inside each posed link mesh,
    and beside it L1 over links of the maximum depth of each link's own sharp features (its
    vertices and points along the edges whose faces fold by 20 degrees or more) inside the
    object: a box edge pressed into a flat face goes in between any object samples;
(e) the deepest interpenetration of two posed link meshes not exempted by
    ``self_collision_filtered_pairs``;
(f) the reported ``metrics`` agree with the recomputed figures;
(g) every loaded contact within cloud_spacing of a sharp edge of the object (faces folding by
    20 degrees or more) pushes within the Coulomb cone about its link's outward normal: the
    object's normal is undefined there, and a link touching the edge can push only along its own;
(h) a robust result (``robust.scenarios``, README "Robust grasps"): every load scenario's own
    field meets (a), (b), (c) and (g) with the scenario's disturbance wrench added to the weight,
    and the reported balance residual and gap are those of the scenarios (their mean L1 residual;
    the gap summed over them).

Signed distances in this module are negative inside (trimesh's own are positive inside and
are negated at the one place they are called).

This module imports nothing from the rest of sipcc_drake, in particular neither the solver's
success test (sipcc_drake/grasp/success.py) nor its metrics: it is the second opinion, and
tests/test_grasp_checker.py checks that it stays independent. ``tests/grasp_checker.py``
re-exports it and is its command line: ``python tests/grasp_checker.py RESULT.json`` prints
the report and exits 0 when it passed, 1 when it failed, 2 when the file could not be read.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

# The paper's success test (Section IV); its balance residual is the L1 norm of [force; torque].
PAPER_PENETRATION_LIMIT_M = 1e-3
PAPER_GAP_LIMIT_NM = 1e-2
PAPER_BALANCE_LIMIT = 1e-2
# What a grasp that holds must meet beyond it (the project's success test, README "Success").
RELATIVE_FORCE_LIMIT = 1e-3  # times m * |g|
RELATIVE_TORQUE_LIMIT = 1e-3  # times m * |g| * L
CONTACT_DISTANCE_LIMIT_M = 2e-4
GAP_PER_NEWTON_LIMIT_M = 2e-4


@dataclass
class ContactCheck:
    """Recomputed figures of one contact (index into ``contacts``), SI units."""

    index: int
    link: str
    normal_force: float  # -force_W . normal_W, N
    tangential_force: float  # ||force_W - (force_W . n) n||, N
    cone_margin: float  # friction * normal_force - tangential_force, N (>= 0 inside the cone)
    distance_to_link: float  # exact signed distance of point_W to the posed link mesh, m (neg. inside)
    reported_distance: float | None  # the JSON's "distance", m
    distance_to_object: float  # exact unsigned distance of point_W to the posed object mesh, m
    normal_angle_deg: float  # angle between normal_W and the object mesh normal at the nearest face
    #: angle between force_W and the link's outward normal, degrees, for a loaded contact within
    #: cloud_spacing of a sharp object edge (where the object's normal is undefined); else None
    edge_force_angle_deg: float | None = None


@dataclass
class ScenarioCheck:
    """Recomputed figures of one load scenario's field of a robust result (h), SI units."""

    name: str
    balance_residual: float  # ||[sum f + m g + w_F; sum (p - com) x f + w_T]||_1
    force_residual: float  # ||sum f + m g + w_F||_2, N
    torque_residual: float  # ||sum (p - com) x f + w_T||_2, N*m
    min_cone_margin: float  # N; negative means some force leaves the cone
    complementarity_gap: float  # sum normal_force * |exact distance_to_link|, N*m
    max_edge_force_angle_deg: float  # as CheckReport's, over this field's loaded contacts


@dataclass
class CheckReport:
    """Every recomputed figure, the failures found, and whether the result passed."""

    path: str | None
    status: str | None
    n_contacts: int
    n_force_contacts: int
    net_force_W: list[float]  # sum f + m g, N
    net_torque_W: list[float]  # sum (p - com) x f, N*m
    balance_residual: float  # ||[net force; net torque]||_1 (the paper's norm)
    balance_residual_l2: float  # ||[net force; net torque]||_2
    contacts: list[ContactCheck]
    min_cone_margin: float  # N; negative means some force leaves the cone
    max_contact_distance: float  # max |distance_to_link| over force-carrying contacts, m
    complementarity_gap: float  # sum normal_force * |exact distance_to_link|, N*m
    complementarity_gap_reported_distances: float  # same with the JSON's distances, N*m
    link_penetration_m: dict[str, float]  # max depth of object surface points inside each link, m
    penetration_m: float  # L1 over links, m
    #: max depth of each link's vertices and sharp-edge points inside the object, m
    link_feature_penetration_m: dict[str, float]
    feature_penetration_m: float  # L1 over links, m
    self_penetration_m: dict[str, float]  # "a|b" -> max depth of one link in the other, m (checked pairs)
    max_self_penetration_m: float
    #: the largest edge_force_angle_deg over the contacts (0 when none lies near a sharp edge)
    max_edge_force_angle_deg: float
    reported_metrics: dict[str, Any]
    #: a robust result's load scenarios (h), one ScenarioCheck each; empty for a plain result
    scenarios: list[ScenarioCheck]
    n_object_points: int  # object surface samples near the links (after the AABB prefilter)
    n_signed_distance_queries: int  # points handed to trimesh's exact signed distance
    time_s: float
    failures: list[str] = field(default_factory=list)
    passed: bool = False

    @property
    def failure_categories(self) -> set[str]:
        """Categories of the failures: balance, friction, distance, complementarity, penetration,
        self_collision, metrics, edge, input."""
        return {failure.split(":", 1)[0] for failure in self.failures}

    def summary(self) -> str:
        """A one-screen human-readable report."""
        lines = [
            f"result: {self.path or '<dict>'}  status: {self.status}",
            f"contacts: {self.n_contacts} ({self.n_force_contacts} carrying force)",
            f"balance residual (L1): {self.balance_residual:.3e}  "
            f"(|sum F| {np.linalg.norm(self.net_force_W):.3e} N, "
            f"|sum T| {np.linalg.norm(self.net_torque_W):.3e} N*m)",
            f"min friction-cone margin: {self.min_cone_margin:.3e} N",
            f"max |contact distance to link|: {self.max_contact_distance * 1e3:.3f} mm",
            f"complementarity gap: {self.complementarity_gap:.3e} N*m "
            f"(with reported distances {self.complementarity_gap_reported_distances:.3e})",
            f"penetration (L1 over links): {self.penetration_m * 1e3:.3f} mm",
        ]
        deep = {k: v for k, v in self.link_penetration_m.items() if v > 0}
        if deep:
            lines.append("  per link [mm]: " + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in deep.items()))
        lines.append(f"link corners and edges in the object (L1 over links): "
                     f"{self.feature_penetration_m * 1e3:.3f} mm")
        deep = {k: v for k, v in self.link_feature_penetration_m.items() if v > 0}
        if deep:
            lines.append("  per link [mm]: " + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in deep.items()))
        lines.append(f"largest force angle from the link's normal at object edges: "
                     f"{self.max_edge_force_angle_deg:.1f} deg")
        for sc in self.scenarios:
            lines.append(f"scenario {sc.name}: balance {sc.balance_residual:.3e} "
                         f"(force {sc.force_residual:.3e} N, torque {sc.torque_residual:.3e} N*m), "
                         f"cone margin {sc.min_cone_margin:.3e} N, gap {sc.complementarity_gap:.3e} N*m, "
                         f"edge angle {sc.max_edge_force_angle_deg:.1f} deg")
        lines.append(
            f"max self-penetration: {self.max_self_penetration_m * 1e3:.3f} mm "
            f"over {len(self.self_penetration_m)} pairs"
        )
        lines.append(
            f"exact signed-distance queries: {self.n_signed_distance_queries} "
            f"(object samples near links: {self.n_object_points}); {self.time_s:.2f} s"
        )
        lines.append("PASSED" if self.passed else f"FAILED ({len(self.failures)}):")
        lines.extend(f"  - {failure}" for failure in self.failures)
        return "\n".join(lines)


# --------------------------------------------------------------------------- geometry helpers


def _pose(matrix: Any, name: str) -> np.ndarray:
    X = np.asarray(matrix, dtype=float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise ValueError(f"{name}: expected a finite 4x4 row-major pose, got shape {X.shape}")
    return X


def _load_mesh(path: str, base_dir: Path | None, cache: dict[str, trimesh.Trimesh]) -> trimesh.Trimesh:
    resolved = Path(path)
    if not resolved.is_absolute() and base_dir is not None:
        resolved = base_dir / resolved
    key = str(resolved)
    if key not in cache:
        if not resolved.is_file():
            raise FileNotFoundError(f"mesh file {resolved} does not exist")
        mesh = trimesh.load(str(resolved), force="mesh", process=True)
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise ValueError(f"mesh file {resolved}: no triangles")
        cache[key] = mesh
    return cache[key]


def _to_frame(X_WF: np.ndarray, p_W: np.ndarray) -> np.ndarray:
    """Points (N, 3) in W expressed in frame F with pose X_WF."""
    return (p_W - X_WF[:3, 3]) @ X_WF[:3, :3]


def _to_world(X_WF: np.ndarray, p_F: np.ndarray) -> np.ndarray:
    return p_F @ X_WF[:3, :3].T + X_WF[:3, 3]


def sample_surface_lattice(vertices: np.ndarray, faces: np.ndarray, spacing: float) -> np.ndarray:
    """Deterministic surface samples: each triangle's barycentric lattice with edges <= spacing,
    plus vertices.

    vertices: (V, 3) m; faces: (F, 3) int. Returns (N, 3) m; every surface point is within about
    spacing / sqrt(3) of a sample (points on shared edges appear more than once).
    """
    if len(faces) == 0:
        return np.asarray(vertices, dtype=float).reshape(-1, 3)
    tri = vertices[faces]  # (F, 3, 3)
    edges = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2).max(axis=1)
    divisions = np.maximum(1, np.ceil(edges / spacing)).astype(int)
    out = [np.asarray(vertices, dtype=float)]
    for k in np.unique(divisions):
        if k < 2:
            continue
        i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
        keep = (i + j <= k) & ~(((i == 0) & (j == 0)) | ((i == k) & (j == 0)) | ((i == 0) & (j == k)))
        b1 = i[keep] / k
        b2 = j[keep] / k
        bary = np.stack([1.0 - b1 - b2, b1, b2], axis=1)  # (L, 3)
        t = tri[divisions == k]  # (Fk, 3, 3)
        out.append(np.einsum("lb,fbc->flc", bary, t).reshape(-1, 3))
    return np.concatenate(out, axis=0)


def sharp_feature_points(vertices: np.ndarray, faces: np.ndarray, spacing: float,
                         angle_deg: float = 20.0, with_vertices: bool = True) -> np.ndarray:
    """A mesh's vertices and points along its sharp edges (the two faces' normals at least
    angle_deg apart, or one face only), at most spacing apart: where a link goes deepest.
    with_vertices False: the sharp edges' points alone (their end points included).

    vertices: (V, 3) m; faces: (F, 3) int. Returns (N, 3) m.
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return vertices.reshape(-1, 3) if with_vertices else np.zeros((0, 3))
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    # each undirected edge with the faces beside it
    ends = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    face_of = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((ends[:, 1], ends[:, 0]))
    ends, face_of = ends[order], face_of[order]
    new = np.ones(len(ends), dtype=bool)
    new[1:] = np.any(ends[1:] != ends[:-1], axis=1)
    group = np.cumsum(new) - 1
    first = np.flatnonzero(new)
    count = np.bincount(group)
    a_face = face_of[first]
    b_face = np.where(count >= 2, face_of[np.minimum(first + 1, len(face_of) - 1)], a_face)
    cos = np.einsum("ij,ij->i", normal[a_face], normal[b_face])
    sharp = (count < 2) | (cos <= np.cos(np.radians(angle_deg)))
    p, r = vertices[ends[first][sharp, 0]], vertices[ends[first][sharp, 1]]
    out = [vertices] if with_vertices else [p, r]
    pieces = np.ceil(np.linalg.norm(r - p, axis=1) / spacing).astype(int)
    for k in np.unique(pieces):
        if k < 2:
            continue
        t = np.arange(1, k)[None, :, None] / k
        chosen = pieces == k
        out.append((p[chosen][:, None] + t * (r - p)[chosen][:, None]).reshape(-1, 3))
    return np.concatenate(out, axis=0)


def _link_normal(parts: list, p_W: np.ndarray) -> np.ndarray | None:
    """The outward unit normal (3,) in W of the nearest of a link's posed meshes at the point p_W
    (3,): from its closest point to p_W when they are apart, else that triangle's normal; None
    without meshes."""
    best = None
    for part in parts:
        p_F = _to_frame(part.X_W, p_W[None])
        closest, distance, triangle = trimesh.proximity.closest_point(part.mesh, p_F)
        if best is None or float(distance[0]) < best[0]:
            offset = p_F[0] - closest[0]
            inside = bool(part.signed_distance_local(p_F)[0] < 0.0)
            if float(distance[0]) > 1e-5:
                n_F = offset / float(distance[0]) * (-1.0 if inside else 1.0)
            else:
                n_F = part.mesh.face_normals[int(triangle[0])]
            best = (float(distance[0]), part.X_W[:3, :3] @ n_F)
    return None if best is None else best[1] / np.linalg.norm(best[1])


class _PosedMesh:
    """A mesh with a world pose, its world AABB and a convex-hull prefilter in its own frame."""

    def __init__(self, name: str, mesh: trimesh.Trimesh, X_W: np.ndarray):
        self.name = name
        self.mesh = mesh
        self.X_W = X_W
        world_vertices = _to_world(X_W, mesh.vertices)
        self.aabb_W = np.stack([world_vertices.min(axis=0), world_vertices.max(axis=0)])
        scale = float(np.linalg.norm(mesh.extents)) or 1.0
        self._eps = 1e-9 * scale
        try:
            self._hull = ConvexHull(mesh.vertices).equations  # (H, 4): n . p + b <= 0 inside
        except Exception:  # degenerate (flat) mesh: fall back to the AABB only
            self._hull = None

    def candidates_inside(self, p_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the points (N, 3) in W that may lie inside the mesh, and those points in the
        mesh frame."""
        lo, hi = self.aabb_W[0] - self._eps, self.aabb_W[1] + self._eps
        idx = np.flatnonzero(np.all((p_W >= lo) & (p_W <= hi), axis=1))
        if idx.size == 0:
            return idx, np.zeros((0, 3))
        p_F = _to_frame(self.X_W, p_W[idx])
        if self._hull is not None:
            inside_hull = np.all(p_F @ self._hull[:, :3].T + self._hull[:, 3] <= self._eps, axis=1)
            idx, p_F = idx[inside_hull], p_F[inside_hull]
        return idx, p_F

    def signed_distance_local(self, p_F: np.ndarray) -> np.ndarray:
        """Exact signed distance (negative inside), m, of points (N, 3) given in the mesh frame."""
        if len(p_F) == 0:
            return np.zeros(0)
        return -np.asarray(trimesh.proximity.signed_distance(self.mesh, p_F), dtype=float)

    def penetration_of(self, p_W: np.ndarray) -> tuple[float, int]:
        """Max depth (>= 0, m) of the points (N, 3) in W inside the mesh, and the number of exact queries."""
        _, p_F = self.candidates_inside(p_W)
        if len(p_F) == 0:
            return 0.0, 0
        depth = -self.signed_distance_local(p_F)
        return float(max(0.0, depth.max())), len(p_F)


def _l1_over_links(depths: dict[str, float], limit: float, what: str, failures: list[str]) -> float:
    """The sum of the per-link depths (m); a "penetration" failure naming the deep links when it
    is not below limit. Both penetration directions are judged by this one rule."""
    total = float(sum(depths.values()))
    if not total < limit:
        deep = ", ".join(f"{k} {v * 1e3:.3f} mm" for k, v in depths.items() if v > 0)
        failures.append(f"penetration: {what} {total * 1e3:.3f} mm >= {limit * 1e3:g} mm ({deep})")
    return total


def _aabbs_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(a[0] <= b[1]) and np.all(b[0] <= a[1]))


# --------------------------------------------------------------------------- the checker


def _net_wrench(points: np.ndarray, forces: np.ndarray, weight_W: np.ndarray, com_W: np.ndarray,
                wrench: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(net force N, net torque about com_W N*m) of forces (K, 3) at points (K, 3), the weight
    weight_W (3,) and, when given, a disturbance wrench (6,) [force; torque]."""
    extra = np.zeros(6) if wrench is None else wrench
    net_force = forces.sum(axis=0) + weight_W + extra[:3]
    net_torque = (np.cross(points - com_W, forces).sum(axis=0) if len(points) else np.zeros(3)) + extra[3:]
    return net_force, net_torque


def _friction(label: str, f_W: np.ndarray, n_W: np.ndarray, mu: float, tolerance: float,
              failures: list[str]) -> tuple[float, float]:
    """(b) for one contact force f_W (3,) N against the unit normal n_W (3,): (normal force,
    tangential force) N; appends a failure when it pulls or leaves the Coulomb cone."""
    fn = float(-f_W @ n_W)
    ft = float(np.linalg.norm(f_W + fn * n_W))
    if fn < -tolerance:
        failures.append(f"friction: {label}: normal force {fn:.4g} N < 0 (the robot pulls on the object)")
    elif ft > mu * fn + tolerance:
        failures.append(f"friction: {label}: tangential force {ft:.4g} N > mu * normal force = "
                        f"{mu * fn:.4g} N")
    return fn, ft


def _link_distance(parts: list, p_W: np.ndarray) -> float:
    """Exact signed distance (m) of p_W (3,) to the nearest of a body's posed meshes; nan without."""
    return min((float(part.signed_distance_local(_to_frame(part.X_W, p_W[None]))[0]) for part in parts),
               default=float("nan"))


def _edge_force_angle(edge_points_W: np.ndarray, cloud_spacing: float, parts: list, p_W: np.ndarray,
                      f_W: np.ndarray) -> float | None:
    """deg between the force f_W at p_W and its link's outward normal (g), for a point within
    cloud_spacing of a sharp object edge (edge_points_W (E, 3)); None elsewhere or without meshes."""
    if not len(edge_points_W) or not np.min(np.linalg.norm(edge_points_W - p_W, axis=1)) <= cloud_spacing:
        return None
    normal_L = _link_normal(parts, p_W)
    if normal_L is None:
        return None
    return float(np.degrees(np.arccos(np.clip(f_W @ normal_L / max(float(np.linalg.norm(f_W)), 1e-300),
                                              -1.0, 1.0))))


@dataclass(frozen=True)
class _FieldLimits:
    """The limits one force field is held to (check_grasp_result's arguments, SI units)."""

    balance: float
    force: float
    torque: float
    contact_distance: float
    cone_tolerance: float
    force_threshold: float
    gap: float
    gap_per_newton: float
    edge_angle_deg: float


def _check_field(scenario: dict, j: int, weight_W: np.ndarray, com_W: np.ndarray, mu: float,
                 limits: _FieldLimits, link_parts: dict[str, list], edge_points_W: np.ndarray,
                 cloud_spacing: float, failures: list[str]) -> tuple[ScenarioCheck, float, int]:
    """(h) for one load scenario of a robust result: its field must balance the weight (weight_W,
    N) plus its wrench_W at the centre of mass, each force lie in its cone, each loaded point on its
    link (link_parts: a body's posed meshes by name), with a small gap, and each force at a sharp
    object edge within the cone about the link's normal. Appends failures naming the scenario;
    returns its ScenarioCheck, its gap with the reported distances (N*m) and the exact distance
    queries made."""
    name = str(scenario.get("name", j))
    where = f"scenario {name!r}"
    contacts = scenario.get("contacts", [])
    wrench = np.asarray(scenario.get("wrench_W", np.zeros(6)), dtype=float).ravel()
    if wrench.shape != (6,) or not np.all(np.isfinite(wrench)):
        failures.append(f"input: {where}: wrench_W must be 6 finite numbers [force N; torque N*m]")
        wrench = np.zeros(6)
    points = np.asarray([c["point_W"] for c in contacts], dtype=float).reshape(-1, 3)
    normals = np.asarray([c["normal_W"] for c in contacts], dtype=float).reshape(-1, 3)
    forces = np.asarray([c["force_W"] for c in contacts], dtype=float).reshape(-1, 3)
    net_force, net_torque = _net_wrench(points, forces, weight_W, com_W, wrench)
    balance = float(np.abs(np.concatenate([net_force, net_torque])).sum())
    if not balance < limits.balance:
        failures.append(f"balance: {where}: L1 residual {balance:.3e} >= {limits.balance:g}")
    if not np.linalg.norm(net_force) <= limits.force:
        failures.append(f"balance: {where}: force residual {np.linalg.norm(net_force):.3e} N > "
                        f"{limits.force:.3e} N")
    if not np.linalg.norm(net_torque) <= limits.torque:
        failures.append(f"balance: {where}: torque residual {np.linalg.norm(net_torque):.3e} N*m > "
                        f"{limits.torque:.3e} N*m")
    margins, gap, gap_reported, total_normal, worst_edge, queries = [], 0.0, 0.0, 0.0, 0.0, 0
    for i, c in enumerate(contacts):
        label = f"{where}: contact {i} (link {c['link']})"
        n = normals[i] / max(float(np.linalg.norm(normals[i])), 1e-300)
        fn, ft = _friction(label, forces[i], n, mu, limits.cone_tolerance, failures)
        margins.append(mu * fn - ft)
        if not fn > limits.force_threshold:
            continue
        parts = link_parts.get(str(c["link"]), [])
        distance = _link_distance(parts, points[i])
        queries += len(parts)
        if not abs(distance) <= limits.contact_distance:
            failures.append(f"distance: {label}: point is {distance * 1e3:.3f} mm from its link "
                            f"(limit {limits.contact_distance * 1e3:g} mm)")
        gap += fn * abs(distance) if np.isfinite(distance) else 0.0
        gap_reported += fn * abs(float(c["distance"])) if c.get("distance") is not None else 0.0
        total_normal += fn
        angle = _edge_force_angle(edge_points_W, cloud_spacing, parts, points[i], forces[i])
        if angle is not None:
            worst_edge = max(worst_edge, angle)
            if angle > limits.edge_angle_deg:
                failures.append(f"edge: {label} lies within {cloud_spacing * 1e3:g} mm of a sharp object "
                                f"edge and its force is {angle:.1f} deg from the link's normal")
    if not gap < limits.gap or not gap <= limits.gap_per_newton * total_normal + 1e-12:
        failures.append(f"complementarity: {where}: gap (exact distances) {gap:.3e} N*m for a total normal "
                        f"force of {total_normal:.3e} N")
    check = ScenarioCheck(name, balance, float(np.linalg.norm(net_force)), float(np.linalg.norm(net_torque)),
                          min(margins, default=0.0), gap, worst_edge)
    return check, gap_reported, queries


def check_grasp_result(
    result: dict | str | Path,
    *,
    cloud_spacing: float = 1e-3,
    balance_limit: float = PAPER_BALANCE_LIMIT,
    penetration_limit: float = PAPER_PENETRATION_LIMIT_M,
    gap_limit: float = PAPER_GAP_LIMIT_NM,
    self_penetration_limit: float = 1e-3,
    contact_tolerance: float = CONTACT_DISTANCE_LIMIT_M,
    relative_force_limit: float = RELATIVE_FORCE_LIMIT,
    relative_torque_limit: float = RELATIVE_TORQUE_LIMIT,
    gap_per_newton_limit: float = GAP_PER_NEWTON_LIMIT_M,
    reported_distance_tolerance: float = 1.5e-3,
    object_surface_tolerance: float = 2e-3,
    cone_tolerance: float = 1e-6,
    force_threshold: float = 1e-6,
    metrics_balance_tolerance: float = 1e-4,
    metrics_penetration_tolerance: float = 1e-3,
    check_self_collision: bool = True,
    edge_angle_tolerance_deg: float = 0.5,
) -> CheckReport:
    """Recompute the physics of a sipcc-grasp result from its JSON alone.

    result: a parsed dict, or the path of the JSON file (mesh paths that are relative are
    taken relative to it). cloud_spacing: object and link surface sampling, m. Limits and
    tolerances in SI units (m, N, N*m); the defaults are the paper's success test and the
    project's conditions beside it (module docstring), and 1.5 mm for agreement with the
    reported (SDF) distances. Contacts whose normal force is below force_threshold (N) are not
    held to the distance tolerance; edge_angle_tolerance_deg: degrees beyond atan(mu) a force at
    an object edge may lean from its link's normal (g). Returns a CheckReport; never raises for
    a physically bad result, only for an unreadable one (ValueError, FileNotFoundError, KeyError).
    """
    start = time.perf_counter()
    path: str | None = None
    base_dir: Path | None = None
    if isinstance(result, (str, Path)):
        path = str(result)
        base_dir = Path(result).resolve().parent
        result = json.loads(Path(result).read_text())
    if not isinstance(result, dict):
        raise ValueError("result: expected a dict or the path of a JSON file")
    failures: list[str] = []
    meshes: dict[str, trimesh.Trimesh] = {}

    # ---- inputs
    obj = result["object"]
    mass = float(obj["mass"])
    com_W = np.asarray(obj["com_W"], dtype=float)
    gravity_W = np.asarray(result.get("gravity_W", [0.0, 0.0, -9.8]), dtype=float)
    mu = float(result["friction"])
    X_WO = _pose(obj["X_WO"], "object.X_WO")
    object_posed = _PosedMesh(str(obj.get("name", "object")), _load_mesh(obj["mesh"], base_dir, meshes), X_WO)

    # a body may have several collision geometries: one entry each, under the body's name
    link_parts: dict[str, list[_PosedMesh]] = {}
    for k, entry in enumerate(result.get("links", [])):
        name = str(entry["name"])
        posed = _PosedMesh(name, _load_mesh(entry["mesh"], base_dir, meshes),
                           _pose(entry["X_WL"], f"links[{k}] ({name}).X_WL"))
        link_parts.setdefault(name, []).append(posed)

    contacts_in = result.get("contacts", [])
    points = np.asarray([c["point_W"] for c in contacts_in], dtype=float).reshape(-1, 3)
    normals = np.asarray([c["normal_W"] for c in contacts_in], dtype=float).reshape(-1, 3)
    forces = np.asarray([c["force_W"] for c in contacts_in], dtype=float).reshape(-1, 3)
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(normals)) and np.all(np.isfinite(forces))):
        failures.append("input: a contact's point_W, normal_W or force_W is not finite")
    norms = np.linalg.norm(normals, axis=1)
    for i in np.flatnonzero(np.abs(norms - 1.0) > 1e-3):
        failures.append(
            f"input: contact {i} (link {contacts_in[i]['link']}): |normal_W| = {norms[i]:.4f}, expected 1"
        )
    unit_normals = normals / np.where(norms > 0, norms, 1.0)[:, None]

    # ---- (a) balance
    net_force, net_torque = _net_wrench(points, forces, mass * gravity_W, com_W)
    balance = float(np.abs(np.concatenate([net_force, net_torque])).sum())
    balance_l2 = float(np.linalg.norm(np.concatenate([net_force, net_torque])))
    if not balance < balance_limit:
        failures.append(
            f"balance: L1 residual {balance:.3e} >= {balance_limit:g} "
            f"(|sum F + m g| = {np.linalg.norm(net_force):.3e} N, "
            f"|sum (p - com) x F| = {np.linalg.norm(net_torque):.3e} N*m)"
        )
    weight = mass * float(np.linalg.norm(gravity_W))
    size = float(np.linalg.norm(object_posed.mesh.extents))
    force_limit, torque_limit = relative_force_limit * weight, relative_torque_limit * weight * size
    if not np.linalg.norm(net_force) <= force_limit:
        failures.append(
            f"balance: force residual {np.linalg.norm(net_force):.3e} N > {relative_force_limit:g} * m g "
            f"= {force_limit:.3e} N"
        )
    if not np.linalg.norm(net_torque) <= torque_limit:
        failures.append(
            f"balance: torque residual {np.linalg.norm(net_torque):.3e} N*m > "
            f"{relative_torque_limit:g} * m g L = "
            f"{torque_limit:.3e} N*m (L = {size:.3f} m)"
        )

    # ---- (b) cone, (c) distances
    contact_checks: list[ContactCheck] = []
    n_queries = 0
    for i, c in enumerate(contacts_in):
        link_name = str(c["link"])
        label = f"contact {i} (link {link_name})"
        fn, ft = _friction(label, forces[i], unit_normals[i], mu, cone_tolerance, failures)
        margin = mu * fn - ft
        if "normal_force" in c and abs(float(c["normal_force"]) - fn) > 1e-6 + 1e-4 * abs(fn):
            failures.append(f"metrics: {label}: reported normal_force {float(c['normal_force']):.6g} N "
                            f"!= -force . normal = {fn:.6g} N")

        parts = link_parts.get(link_name)
        if parts is None:
            failures.append(f"input: {label}: link is not in the result's links list")
            distance = float("nan")
        else:  # the nearest of the body's geometries
            distance = _link_distance(parts, points[i])
            n_queries += len(parts)
        reported = c.get("distance")
        reported = None if reported is None else float(reported)
        if fn > force_threshold and not abs(distance) <= contact_tolerance:
            failures.append(f"distance: {label}: point is {distance * 1e3:.3f} mm from its link "
                            f"(limit {contact_tolerance * 1e3:g} mm)")
        if (reported is not None and np.isfinite(distance)
                and abs(reported - distance) > reported_distance_tolerance):
            failures.append(
                f"distance: {label}: reported distance {reported * 1e3:.3f} mm, "
                f"recomputed {distance * 1e3:.3f} mm "
                f"(tolerance {reported_distance_tolerance * 1e3:g} mm)"
            )
        p_O = _to_frame(X_WO, points[i : i + 1])
        closest, object_distance, triangle = trimesh.proximity.closest_point(object_posed.mesh, p_O)
        object_distance = float(object_distance[0])
        n_O = object_posed.mesh.face_normals[int(triangle[0])] @ X_WO[:3, :3].T
        angle = float(np.degrees(np.arccos(np.clip(n_O @ unit_normals[i], -1.0, 1.0))))
        if object_distance > object_surface_tolerance:
            failures.append(
                f"distance: {label}: point is {object_distance * 1e3:.3f} mm off the object surface"
            )
        contact_checks.append(
            ContactCheck(i, link_name, fn, ft, margin, distance, reported, object_distance, angle)
        )

    force_contacts = [cc for cc in contact_checks if cc.normal_force > force_threshold]
    gap = float(sum(max(cc.normal_force, 0.0) * abs(cc.distance_to_link)
                    for cc in contact_checks if np.isfinite(cc.distance_to_link)))
    gap_reported = float(
        sum(max(cc.normal_force, 0.0) * abs(cc.reported_distance)
            for cc in contact_checks if cc.reported_distance is not None)
    )
    if not gap < gap_limit:
        failures.append(f"complementarity: gap (exact distances) {gap:.3e} N*m >= {gap_limit:g}")
    total_normal = float(sum(max(cc.normal_force, 0.0) for cc in contact_checks))
    if not gap <= gap_per_newton_limit * total_normal + 1e-12:
        failures.append(
            f"complementarity: gap (exact distances) {gap:.3e} N*m > "
            f"{gap_per_newton_limit * 1e3:g} mm times the "
            f"total normal force {total_normal:.3e} N"
        )
    if not force_contacts:
        failures.append(
            f"balance: no contact carries force (normal force > {force_threshold:g} N): nothing is held"
        )

    # ---- (d) penetration of the posed links into the object
    link_penetration: dict[str, float] = {}
    n_object_points = 0
    faces_W = _to_world(X_WO, object_posed.mesh.vertices)[object_posed.mesh.faces]  # (F, 3, 3)
    face_lo, face_hi = faces_W.min(axis=1), faces_W.max(axis=1)
    for name, link in ((name, part) for name, parts in link_parts.items() for part in parts):
        lo, hi = link.aabb_W
        near = np.all((face_hi >= lo) & (face_lo <= hi), axis=1)
        if not near.any():
            link_penetration.setdefault(name, 0.0)
            continue
        # Sample only the object faces touching this link's box: cheap, and the samples are the
        # same as sampling the whole object there.
        used = np.unique(object_posed.mesh.faces[near])
        remap = -np.ones(len(object_posed.mesh.vertices), dtype=int)
        remap[used] = np.arange(len(used))
        samples_O = sample_surface_lattice(
            object_posed.mesh.vertices[used], remap[object_posed.mesh.faces[near]], cloud_spacing
        )
        samples_W = _to_world(X_WO, samples_O)
        n_object_points += len(samples_W)
        depth, queries = link.penetration_of(samples_W)
        n_queries += queries
        link_penetration[name] = max(link_penetration.get(name, 0.0), depth)
    penetration = _l1_over_links(link_penetration, penetration_limit, "L1 over links", failures)
    # the other direction: the links' corners and sharp edges inside the object
    feature_penetration: dict[str, float] = {}
    for name, link in ((name, part) for name, parts in link_parts.items() for part in parts):
        features_W = _to_world(link.X_W, sharp_feature_points(link.mesh.vertices, link.mesh.faces,
                                                              cloud_spacing))
        depth, queries = object_posed.penetration_of(features_W)
        n_queries += queries
        feature_penetration[name] = max(feature_penetration.get(name, 0.0), depth)
    feature_total = _l1_over_links(feature_penetration, penetration_limit,
                                   "link corners and edges in the object, L1 over links", failures)

    # ---- (e) self-collision
    filtered = {frozenset(map(str, pair)) for pair in result.get("self_collision_filtered_pairs", [])}
    self_penetration: dict[str, float] = {}
    if check_self_collision:
        link_samples: dict[int, np.ndarray] = {}
        names = list(link_parts)
        for a_i, a in enumerate(names):
            for b in names[a_i + 1 :]:
                if frozenset((a, b)) in filtered or a == b:
                    continue
                worst = 0.0
                for la in link_parts[a]:
                    for lb in link_parts[b]:
                        if not _aabbs_overlap(la.aabb_W, lb.aabb_W):
                            continue
                        for src, dst in ((la, lb), (lb, la)):
                            if id(src) not in link_samples:
                                local = sample_surface_lattice(
                                    src.mesh.vertices, src.mesh.faces, cloud_spacing
                                )
                                link_samples[id(src)] = _to_world(src.X_W, local)
                            depth, queries = dst.penetration_of(link_samples[id(src)])
                            n_queries += queries
                            worst = max(worst, depth)
                self_penetration[f"{a}|{b}"] = worst
                if not worst < self_penetration_limit:
                    failures.append(
                        f"self_collision: links {a} and {b} interpenetrate by {worst * 1e3:.3f} mm "
                        f"(limit {self_penetration_limit * 1e3:g} mm)"
                    )
    max_self = max(self_penetration.values(), default=0.0)

    # ---- (g) loaded contacts at sharp object edges push along their link's normal
    edge_points_W = _to_world(X_WO, sharp_feature_points(object_posed.mesh.vertices, object_posed.mesh.faces,
                                                         0.25 * cloud_spacing, with_vertices=False))
    if len(edge_points_W) and force_contacts:
        cone_deg = float(np.degrees(np.arctan(mu)))
        for cc in force_contacts:
            angle = _edge_force_angle(edge_points_W, cloud_spacing, link_parts.get(cc.link, []),
                                      points[cc.index], forces[cc.index])
            cc.edge_force_angle_deg = angle
            if angle is not None and angle > cone_deg + edge_angle_tolerance_deg:
                failures.append(
                    f"edge: contact {cc.index} (link {cc.link}) lies within {cloud_spacing * 1e3:g} mm of a "
                    f"sharp object edge and its force is {cc.edge_force_angle_deg:.1f} deg from the link's "
                    f"normal (friction cone {cone_deg:.1f} deg): the link cannot push that way"
                )
    max_edge_angle = max((cc.edge_force_angle_deg for cc in contact_checks
                          if cc.edge_force_angle_deg is not None), default=0.0)

    # ---- (h) a robust result: every load scenario's own field
    limits = _FieldLimits(balance_limit, force_limit, torque_limit, contact_tolerance, cone_tolerance,
                          force_threshold, gap_limit, gap_per_newton_limit,
                          float(np.degrees(np.arctan(mu))) + edge_angle_tolerance_deg)
    scenario_checks, scenario_gap_reported = [], 0.0
    for j, scenario in enumerate((result.get("robust") or {}).get("scenarios", [])):
        check, reported, queries = _check_field(scenario, j, mass * gravity_W, com_W, mu, limits, link_parts,
                                                edge_points_W, cloud_spacing, failures)
        scenario_checks.append(check)
        scenario_gap_reported += reported
        n_queries += queries
    if scenario_checks:  # the solver reports the scenarios' mean residual and their summed gap
        balance_reported_as = float(np.mean([sc.balance_residual for sc in scenario_checks]))
        gap_reported = scenario_gap_reported
    else:
        balance_reported_as = balance

    # ---- (f) reported metrics
    metrics = dict(result.get("metrics", {}))
    if ("balance_residual" in metrics
            and abs(float(metrics["balance_residual"]) - balance_reported_as) > metrics_balance_tolerance):
        failures.append(f"metrics: reported balance_residual {float(metrics['balance_residual']):.3e}, "
                        f"recomputed {balance_reported_as:.3e}"
                        + (" (the mean over the load scenarios)" if scenario_checks else ""))
    if ("penetration_m" in metrics
            and abs(float(metrics["penetration_m"]) - penetration) > metrics_penetration_tolerance):
        failures.append(
            f"metrics: reported penetration_m {float(metrics['penetration_m']) * 1e3:.3f} mm, "
            f"recomputed {penetration * 1e3:.3f} mm"
        )
    if "complementarity_gap" in metrics and contacts_in and all("distance" in c for c in contacts_in):
        reported_gap = float(metrics["complementarity_gap"])
        # Index points without force contribute nothing, so the contacts' sum is the whole gap. A
        # robust result's gap sums every load scenario's normal forces (its complementarity acts
        # on their sum), and `contacts` is the gravity scenario's field alone: gap_reported is
        # then the scenarios' sum (h).
        expected = gap_reported
        if abs(reported_gap - expected) > 1e-5 + 1e-2 * abs(expected):
            failures.append(
                f"metrics: reported complementarity_gap {reported_gap:.3e} N*m, "
                f"sum of normal_force * |distance| "
                f"over contacts {expected:.3e}"
            )
    if "success" in metrics and all(
        k in metrics for k in ("penetration_m", "complementarity_gap", "balance_residual")
    ):
        expected = (
            float(metrics["penetration_m"]) < PAPER_PENETRATION_LIMIT_M
            and float(metrics["complementarity_gap"]) < PAPER_GAP_LIMIT_NM
            and float(metrics["balance_residual"]) < PAPER_BALANCE_LIMIT
        )
        conditions = metrics.get("conditions") or {}
        expected = expected and all(bool(c.get("passed")) for c in conditions.values())
        if bool(metrics["success"]) and not expected:
            failures.append(
                f"metrics: reported success {metrics['success']} contradicts the reported metrics"
            )
    if str(result.get("status")) == "converged" and not bool(metrics.get("success", False)):
        failures.append("metrics: status 'converged' but metrics.success is not true")

    return CheckReport(
        path=path,
        status=result.get("status"),
        n_contacts=len(contacts_in),
        n_force_contacts=len(force_contacts),
        net_force_W=net_force.tolist(),
        net_torque_W=net_torque.tolist(),
        balance_residual=balance,
        balance_residual_l2=balance_l2,
        contacts=contact_checks,
        min_cone_margin=min((cc.cone_margin for cc in contact_checks), default=0.0),
        max_contact_distance=max((abs(cc.distance_to_link) for cc in force_contacts), default=0.0),
        complementarity_gap=gap,
        complementarity_gap_reported_distances=gap_reported,
        link_penetration_m=link_penetration,
        penetration_m=penetration,
        link_feature_penetration_m=feature_penetration,
        feature_penetration_m=feature_total,
        self_penetration_m=self_penetration,
        max_self_penetration_m=max_self,
        max_edge_force_angle_deg=max_edge_angle,
        reported_metrics=metrics,
        scenarios=scenario_checks,
        n_object_points=n_object_points,
        n_signed_distance_queries=n_queries,
        time_s=time.perf_counter() - start,
        failures=failures,
        passed=not failures,
    )
