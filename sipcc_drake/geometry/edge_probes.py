"""Probe points beside an object's sharp edges: where a cloud point's normal says too little.

A cloud point within a spacing or two of a sharp edge carries the normal of its own face, but
a link touching it may touch the edge itself, tilted toward the other face, and then pushes
along its own normal, not the face's. Seen from the point, such a link lifts off the face as
one moves away from the edge: a probe point on the same face, a little farther from the edge,
tells a flush link (the same distance at both) from a tilted one (a larger distance at the
probe). This module finds, per cloud point near a sharp edge, that probe among the cloud's own
points, so that a caller can compare distances it already knows how to compute.

Everything is in one frame (the cloud's and the mesh's), metres.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from sipcc_drake.geometry.mesh_features import DEFAULT_SHARP_ANGLE_DEG, sharp_edges

#: edge_probes' code of a point farther than its radius from every sharp edge
NO_EDGE = -1
#: edge_probes' code of a point near a sharp edge without a probe on its own face
NO_PROBE = -2
#: the probe's normal must lie within this (degrees) of its point's: the same face
_SAME_FACE_DEG = 10.0


def edge_samples(vertices: np.ndarray, faces: np.ndarray, spacing: float,
                 angle_deg: float = DEFAULT_SHARP_ANGLE_DEG) -> tuple[np.ndarray, np.ndarray]:
    """Points along a mesh's sharp edges at most spacing (m) apart, (K, 3), and the unit edge
    direction at each, (K, 3); both empty (0, 3) when the mesh has no sharp edge."""
    if not spacing > 0.0:
        raise ValueError(f"edge_samples: spacing must be > 0 m, got {spacing!r}")
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    edges = sharp_edges(vertices, faces, angle_deg)
    if not len(edges):
        return np.zeros((0, 3)), np.zeros((0, 3))
    a, b = vertices[edges[:, 0]], vertices[edges[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    keep = length > 0.0
    a, b, length = a[keep], b[keep], length[keep]
    parts = np.maximum(1, np.ceil(length / spacing)).astype(np.int64)
    owner = np.repeat(np.arange(len(a)), parts + 1)
    fraction = np.concatenate([np.arange(k + 1) / k for k in parts])
    points = a[owner] + fraction[:, None] * (b - a)[owner]
    directions = ((b - a) / length[:, None])[owner]
    return points, directions


def edge_probes(points: np.ndarray, normals: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                radius: float, probe_distance: float,
                angle_deg: float = DEFAULT_SHARP_ANGLE_DEG) -> np.ndarray:
    """(N,) int: per cloud point (points, normals: (N, 3), unit outward normals) within radius (m)
    of a sharp edge of the mesh (vertices (V, 3), faces (F, 3)), the index of the cloud point
    nearest the spot probe_distance (m) from it, in its tangent plane, away from the nearest
    edge; NO_EDGE (-1) for the points farther than radius from every sharp edge, and NO_PROBE
    (-2) for those near one whose probe lies on another face (a corner, a strip narrower than
    probe_distance) or is the point itself.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    out = np.full(len(points), NO_EDGE, dtype=np.int64)
    samples, directions = edge_samples(vertices, faces, 0.25 * radius, angle_deg)
    if not len(samples) or not len(points):
        return out
    distance, nearest = cKDTree(samples).query(points, distance_upper_bound=radius)
    near = np.flatnonzero(np.isfinite(distance))
    if not near.size:
        return out
    p, n = points[near], normals[near]
    e = directions[nearest[near]]
    away = p - samples[nearest[near]]
    away -= np.einsum("ij,ij->i", away, e)[:, None] * e  # perpendicular to the edge
    away -= np.einsum("ij,ij->i", away, n)[:, None] * n  # in the tangent plane
    length = np.linalg.norm(away, axis=1)
    if np.any(length <= 1e-9):  # a point on the edge line itself: into its face, across the edge
        on_edge = length <= 1e-9
        inward = np.cross(n[on_edge], e[on_edge])
        centroid_side = np.sign(np.einsum("ij,ij->i", inward, points.mean(axis=0) - p[on_edge]))
        away[on_edge] = inward * np.where(centroid_side == 0, 1.0, centroid_side)[:, None]
        length = np.linalg.norm(away, axis=1)
    away /= length[:, None]
    _, probe = cKDTree(points).query(p + probe_distance * away)
    same_face = np.einsum("ij,ij->i", normals[probe], n) >= np.cos(np.radians(_SAME_FACE_DEG))
    farther = np.linalg.norm(points[probe] - p, axis=1) >= 0.5 * probe_distance
    good = same_face & farther & (probe != near)
    out[near] = np.where(good, probe, NO_PROBE)
    return out
