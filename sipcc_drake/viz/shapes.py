"""Many small shapes merged into one triangle mesh, so a frame costs one Meshcat call per colour.

Meshcat has no arrow primitive: an arrow is a cylinder shaft plus a cone head. Every function
returns (vertices (M, 3) float, faces (K, 3) int32) in the frame of its input points.
"""

from __future__ import annotations

import functools

import numpy as np
import trimesh

Mesh = tuple[np.ndarray, np.ndarray]

#: Sides of the arrows' shafts and heads.
ARROW_SIDES = 12


def empty_mesh() -> Mesh:
    """A mesh with no vertices and no faces."""
    return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32)


def merge(meshes: list[Mesh]) -> Mesh:
    """One mesh holding all of ``meshes`` (face indices shifted)."""
    meshes = [m for m in meshes if len(m[1])]
    if not meshes:
        return empty_mesh()
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes[:-1]])
    vertices = np.concatenate([v for v, _ in meshes])
    faces = np.concatenate([f + o for (_, f), o in zip(meshes, offsets)])
    return vertices, faces.astype(np.int32)


@functools.lru_cache(maxsize=1)
def _unit_sphere() -> Mesh:
    sphere = trimesh.creation.icosphere(subdivisions=1)
    return np.asarray(sphere.vertices, dtype=float), np.asarray(sphere.faces, dtype=np.int32)


def spheres(centers: np.ndarray, radius: float) -> Mesh:
    """Spheres (80 triangles each) of ``radius`` m at ``centers`` (N, 3)."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    if len(centers) == 0:
        return empty_mesh()
    unit_v, unit_f = _unit_sphere()
    vertices = (centers[:, None, :] + radius * unit_v[None, :, :]).reshape(-1, 3)
    faces = (unit_f[None, :, :] + len(unit_v) * np.arange(len(centers))[:, None, None]).reshape(-1, 3)
    return vertices, faces.astype(np.int32)


def _frames_along(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (N, 3) each, orthogonal to the unit ``directions`` and to each other."""
    helper = np.zeros_like(directions)
    helper[np.arange(len(directions)), np.argmin(np.abs(directions), axis=1)] = 1.0
    u = np.cross(directions, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(directions, u)


@functools.lru_cache(maxsize=1)
def _arrow_faces() -> np.ndarray:
    """Faces of one arrow; vertices: shaft rings 0 and 1, head ring 2, apex, tail centre (see arrows())."""
    n = ARROW_SIDES
    i = np.arange(n)
    j = (i + 1) % n
    apex, tail = 3 * n, 3 * n + 1
    shaft = np.concatenate([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
    # The head's base is an annulus from the shaft's top ring (radius r) to the head ring (R).
    head_base = np.concatenate(
        [np.column_stack([n + j, n + i, 2 * n + i]), np.column_stack([n + j, 2 * n + i, 2 * n + j])]
    )
    cone = np.column_stack([2 * n + i, 2 * n + j, np.full(n, apex)])
    tail_cap = np.column_stack([j, i, np.full(n, tail)])
    return np.concatenate([shaft, head_base, cone, tail_cap]).astype(np.int32)


def arrows(tails: np.ndarray, vectors: np.ndarray, shaft_radius: float, min_length: float = 0.0) -> Mesh:
    """Arrows from ``tails`` (N, 3) along ``vectors`` (N, 3), both m; shorter than min_length skipped.

    The head is 2.2 shaft radii wide and up to 10 shaft radii long (at most 40 % of the arrow).
    """
    tails = np.asarray(tails, dtype=float).reshape(-1, 3)
    vectors = np.asarray(vectors, dtype=float).reshape(-1, 3)
    lengths = np.linalg.norm(vectors, axis=1)
    keep = np.isfinite(lengths) & (lengths > max(min_length, 0.0)) & (lengths > 0.0)
    if not np.any(keep):
        return empty_mesh()
    tails, vectors, lengths = tails[keep], vectors[keep], lengths[keep]
    d = vectors / lengths[:, None]
    u, v = _frames_along(d)
    n = ARROW_SIDES
    angles = 2.0 * np.pi * np.arange(n) / n
    ring = np.cos(angles)[None, :, None] * u[:, None, :] + np.sin(angles)[None, :, None] * v[:, None, :]
    head_length = np.minimum(0.4 * lengths, 10.0 * shaft_radius)
    neck = tails + d * (lengths - head_length)[:, None]
    head_radius = 2.2 * shaft_radius
    vertices = np.concatenate(
        [
            tails[:, None, :] + shaft_radius * ring,
            neck[:, None, :] + shaft_radius * ring,
            neck[:, None, :] + head_radius * ring,
            (tails + vectors)[:, None, :],
            tails[:, None, :],
        ],
        axis=1,
    )  # (N, 3n + 2, 3)
    per_arrow = vertices.shape[1]
    faces = _arrow_faces()[None, :, :] + per_arrow * np.arange(len(tails))[:, None, None]
    return vertices.reshape(-1, 3), faces.reshape(-1, 3).astype(np.int32)
