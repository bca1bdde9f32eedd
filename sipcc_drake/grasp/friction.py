"""Polyhedral friction cones at object surface points (paper Sec. IV.B).

The force a robot applies to the object at a surface point with outward normal
n is ``f = f_N * (-n) + sum_j f_j * t_j``: it pushes into the object, and the
friction components run along unit tangents t_j evenly spaced around n.
The pyramid ``sum_j f_j <= mu * f_N`` lies inside the true cone, so a force it
admits always satisfies Coulomb's law.
"""

from __future__ import annotations

import numpy as np


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (N, 3) each, orthogonal to the unit normals (N, 3) and to each other."""
    normals = np.asarray(normals, dtype=float)
    # Cross with the world axis least aligned with n: never degenerate.
    helper = np.zeros_like(normals)
    axis = np.argmin(np.abs(normals), axis=1)
    helper[np.arange(len(normals)), axis] = 1.0
    t1 = np.cross(normals, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    return t1, t2


def force_directions(normals: np.ndarray, num_edges: int) -> np.ndarray:
    """(N, num_edges + 1, 3): unit force directions per point, edges first, the push last.

    Column ``num_edges`` is ``-n`` (the normal force on the object); columns
    ``0..num_edges-1`` are the friction edges.
    """
    normals = np.asarray(normals, dtype=float)
    t1, t2 = tangent_basis(normals)
    angles = 2.0 * np.pi * np.arange(num_edges) / num_edges
    edges = (
        np.cos(angles)[None, :, None] * t1[:, None, :]
        + np.sin(angles)[None, :, None] * t2[:, None, :]
    )
    return np.concatenate([edges, -normals[:, None, :]], axis=1)


def pyramid_matrix(friction: float, num_edges: int) -> np.ndarray:
    """(1, num_edges + 1): the row A with ``A @ z >= 0`` meaning ``sum(edges) <= mu * f_N``."""
    row = -np.ones((1, num_edges + 1))
    row[0, num_edges] = friction
    return row
