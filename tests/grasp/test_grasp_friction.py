"""The friction pyramid of sipcc_drake.grasp.friction (paper Sec. IV.B)."""

from __future__ import annotations

import numpy as np
import pytest

from sipcc_drake.grasp.friction import force_directions, pyramid_matrix, tangent_basis


def random_normals(n: int, seed: int) -> np.ndarray:
    """Unit normals spread over the sphere, plus the axis-aligned ones (degenerate for naive bases)."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    axes = np.vstack([np.eye(3), -np.eye(3)])
    v = np.vstack([v, axes])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_tangent_basis_is_orthonormal():
    """The two tangents are unit, orthogonal to each other and to the normal, for any normal."""
    n = random_normals(200, 0)
    t1, t2 = tangent_basis(n)
    for t in (t1, t2):
        np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.sum(t * n, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(t1 * t2, axis=1), 0.0, atol=1e-12)


@pytest.mark.parametrize("edges", [3, 6, 8])
def test_edges_are_unit_tangents_evenly_spaced(edges):
    """Every friction edge is a unit tangent, consecutive edges are 2 pi / m apart, and they sum to zero."""
    n = random_normals(50, 1)
    D = force_directions(n, edges)
    assert D.shape == (len(n), edges + 1, 3)
    E = D[:, :edges]
    np.testing.assert_allclose(np.linalg.norm(E, axis=2), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("nej,nj->ne", E, n), 0.0, atol=1e-12)
    cosines = np.einsum("nej,nej->ne", E, np.roll(E, -1, axis=1))
    np.testing.assert_allclose(cosines, np.cos(2 * np.pi / edges), atol=1e-12)
    np.testing.assert_allclose(E.sum(axis=1), 0.0, atol=1e-12)


def test_last_direction_pushes_into_the_object():
    """The normal-force direction is -n: the robot pushes against the outward normal."""
    n = random_normals(20, 2)
    np.testing.assert_allclose(force_directions(n, 6)[:, 6], -n)


def test_pyramid_row_encodes_sum_of_edges_below_mu_normal():
    """A @ z >= 0 holds exactly when sum(edge magnitudes) <= mu * normal magnitude."""
    A = pyramid_matrix(0.7, 6)
    assert A.shape == (1, 7)
    z_ok = np.r_[np.full(6, 0.1), 0.6 / 0.7]
    z_bad = np.r_[np.full(6, 0.1), 0.6 / 0.7 - 1e-6]
    assert (A @ z_ok)[0] >= -1e-15
    assert (A @ z_bad)[0] < 0


@pytest.mark.parametrize("mu", [0.0, 0.3, 0.7, 1.5])
def test_pyramid_lies_inside_the_coulomb_cone(mu):
    """Any force the pyramid admits (z >= 0, A z >= 0) satisfies |f_t| <= mu f_N, also at its vertices."""
    rng = np.random.default_rng(3)
    normals = random_normals(30, 4)
    D = force_directions(normals, 6)
    A = pyramid_matrix(mu, 6)
    for i, n in enumerate(normals):
        # random admissible z, and the pyramid's vertices (all friction on one edge)
        Z = rng.uniform(0, 1, size=(200, 7))
        Z[:, 6] = rng.uniform(0.1, 2.0, 200)
        scale = np.minimum(1.0, mu * Z[:, 6] / np.maximum(Z[:, :6].sum(axis=1), 1e-300))
        Z[:, :6] *= scale[:, None]
        vertices = np.zeros((6, 7))
        vertices[:, 6] = 1.0
        vertices[np.arange(6), np.arange(6)] = mu
        Z = np.vstack([Z, vertices])
        assert np.all(Z @ A.T >= -1e-12)
        f = Z @ D[i]
        normal = -(f @ n)
        tangential = np.linalg.norm(f + normal[:, None] * n, axis=1)
        assert np.all(normal > 0)
        assert np.all(tangential <= mu * normal + 1e-12)
