"""Points that stand for a mesh where a point cloud cannot: its sharp features and a dense lattice.

The SIPCC sees the object only at its cloud points, about cloud_res apart. A box-shaped link
pressed edge-first into a flat face slips between them: its edges and corners go in, no cloud
point does. Two samplings see it:

* ``feature_points``: a mesh's vertices and points along its sharp edges (those whose two
  faces fold by more than an angle), the places where a link goes deepest into a surface;
* ``surface_lattice``: a surface sampled on each triangle's barycentric lattice, every point
  of it within spacing / sqrt(3) of a sample, the way the independent checker samples it.

Everything is in the mesh's own frame, metres.
"""

from __future__ import annotations

import numpy as np

#: edges whose faces fold by at least this (degrees) are sharp; 0 takes every edge
DEFAULT_SHARP_ANGLE_DEG = 20.0


def mesh_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (E, 2) int of a triangle mesh (faces (F, 3) int), and for each the
    (E, 2) faces on its two sides (-1 where an open edge has only one)."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    owner = np.repeat(np.arange(len(faces)), 3)
    key = np.sort(directed, axis=1)
    edges, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    sides = -np.ones((len(edges), 2), dtype=np.int64)
    order = np.argsort(inverse, kind="stable")
    first = np.ones(len(order), dtype=bool)
    first[1:] = inverse[order][1:] != inverse[order][:-1]
    sides[inverse[order][first], 0] = owner[order][first]
    second = ~first
    sides[inverse[order][second], 1] = owner[order][second]
    return edges, sides


def sharp_edges(
    vertices: np.ndarray, faces: np.ndarray, angle_deg: float = DEFAULT_SHARP_ANGLE_DEG
) -> np.ndarray:
    """(E', 2) int: the edges whose two faces' normals differ by at least angle_deg (and open edges)."""
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    edges, sides = mesh_edges(faces)
    if angle_deg <= 0.0 or not len(edges):
        return edges
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1), 1e-300)[:, None]
    open_edge = sides[:, 1] < 0
    cos = np.einsum("ij,ij->i", normals[sides[:, 0]], normals[np.where(open_edge, sides[:, 0], sides[:, 1])])
    return edges[open_edge | (cos <= np.cos(np.radians(angle_deg)))]


def feature_points(
    vertices: np.ndarray, faces: np.ndarray, spacing: float, angle_deg: float = DEFAULT_SHARP_ANGLE_DEG
) -> np.ndarray:
    """(K, 3) the mesh's vertices, then points along its sharp edges at most spacing (m) apart
    (each edge split into ceil(length / spacing) equal parts, its end points not repeated)."""
    if not spacing > 0.0:
        raise ValueError(f"feature_points: spacing must be > 0 m, got {spacing!r}")
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    edges = sharp_edges(vertices, faces, angle_deg)
    out = [vertices]
    if len(edges):
        a, b = vertices[edges[:, 0]], vertices[edges[:, 1]]
        parts = np.ceil(np.linalg.norm(b - a, axis=1) / spacing).astype(np.int64)
        for k in np.unique(parts[parts > 1]):
            chosen = parts == k
            t = np.arange(1, k) / k  # interior points only
            out.append((a[chosen][:, None] + t[None, :, None] * (b - a)[chosen][:, None]).reshape(-1, 3))
    return np.concatenate(out, axis=0)


def surface_lattice(vertices: np.ndarray, faces: np.ndarray, spacing: float) -> np.ndarray:
    """(N, 3) the vertices and each triangle's barycentric lattice, k = ceil(longest edge / spacing)
    parts per side: every surface point lies within spacing / sqrt(3) of a sample."""
    if not spacing > 0.0:
        raise ValueError(f"surface_lattice: spacing must be > 0 m, got {spacing!r}")
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    out = [vertices]
    if not len(faces):
        return vertices.copy()
    tri = vertices[faces]
    longest = np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2).max(axis=1)
    parts = np.maximum(1, np.ceil(longest / spacing)).astype(np.int64)
    for k in np.unique(parts[parts > 1]):
        i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
        i, j = i.ravel(), j.ravel()
        keep = (i + j <= k) & (i + j > 0) & (i != k) & (j != k)  # the three corners are vertices
        weights = np.stack([1.0 - (i[keep] + j[keep]) / k, i[keep] / k, j[keep] / k], axis=1)
        out.append(np.einsum("lb,fbc->flc", weights, tri[parts == k]).reshape(-1, 3))
    return np.concatenate(out, axis=0)
