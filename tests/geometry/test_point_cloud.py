"""Tests of sipcc_drake.geometry.point_cloud: spacing, normals, queries, cache."""

from __future__ import annotations

import igl
import numpy as np
import pytest
import trimesh
from geometry_helpers import MESHES, box_mesh, capsule_mesh
from pydrake.math import RigidTransform, RollPitchYaw
from scipy.spatial import cKDTree
from tolerances import DISTANCE_ATOL, assert_k_smallest, assert_selection

from sipcc_drake.errors import InputError
from sipcc_drake.geometry import (
    ObjectPointCloud,
    load_point_cloud,
    sample_point_cloud,
)
from sipcc_drake.geometry import point_cloud as cloud_module

SPACING = 1e-3


@pytest.fixture(scope="module", params=sorted(MESHES))
def mesh_and_cloud(request):
    mesh = MESHES[request.param]()
    return mesh, sample_point_cloud(mesh, SPACING)


def test_spacing(mesh_and_cloud):
    """Nearest-neighbour distances have a median within 30 % of the spacing, few are tiny."""
    _, cloud = mesh_and_cloud
    dist, _ = cKDTree(cloud.points).query(cloud.points, k=2)
    nn = dist[:, 1]
    assert abs(np.median(nn) / SPACING - 1.0) < 0.3
    assert np.percentile(nn, 2) > 0.5 * SPACING
    assert np.percentile(nn, 98) < 2.0 * SPACING


def test_points_on_surface(mesh_and_cloud):
    """Every sample lies on the mesh surface."""
    mesh, cloud = mesh_and_cloud
    _, dist, _ = trimesh.proximity.closest_point(mesh, cloud.points[::20])
    assert dist.max() < 1e-9


def test_normals_unit_and_outward(mesh_and_cloud):
    """Normals are unit length; stepping along them leaves the solid, against them enters it."""
    mesh, cloud = mesh_and_cloud
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-12)
    V, F = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    winding = igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_WINDING_NUMBER

    def signed(p):
        return igl.signed_distance(p, V, F, sign_type=winding)[0]

    eps = 2e-4
    assert np.all(signed(cloud.points + eps * cloud.normals) > 0)
    assert np.mean(signed(cloud.points - eps * cloud.normals) < 0) > 0.99


def test_capsule_normals_are_smooth():
    """On a capsule the interpolated normals match the analytic normals closely."""
    mesh = capsule_mesh()  # axis z, cylinder |z| <= 0.025, radius 0.015
    cloud = sample_point_cloud(mesh, SPACING)
    p = cloud.points
    axis_point = np.zeros_like(p)
    axis_point[:, 2] = np.clip(p[:, 2], -0.025, 0.025)
    exact = (p - axis_point) / np.linalg.norm(p - axis_point, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", exact, cloud.normals), -1, 1)))
    assert np.percentile(angle, 99) < 3.0


def test_box_normals_follow_faces():
    """Across a box's sharp edges each sample takes its own face's normal."""
    cloud = sample_point_cloud(box_mesh(), SPACING)
    axis_aligned = np.max(np.abs(cloud.normals), axis=1)
    np.testing.assert_allclose(axis_aligned, 1.0, atol=1e-9)


def test_sample_count_scales_with_area():
    """Halving the spacing roughly quadruples the point count."""
    mesh = capsule_mesh()
    n1 = len(sample_point_cloud(mesh, 2e-3))
    n2 = len(sample_point_cloud(mesh, 1e-3))
    assert 3.4 < n2 / n1 < 4.6
    assert 0.5 < n2 * SPACING**2 / mesh.area < 1.2


def test_thin_wall_keeps_both_sides():
    """Both faces of a wall thinner than the spacing are sampled (opposite normals do not exclude)."""
    wall = trimesh.creation.box((0.04, 0.04, 0.4e-3))
    cloud = sample_point_cloud(wall, SPACING)
    up = (cloud.normals[:, 2] > 0.9).sum()
    down = (cloud.normals[:, 2] < -0.9).sum()
    assert up > 1000 and down > 1000 and abs(up - down) < 0.1 * up


def test_deterministic_seed():
    """The same seed gives the same cloud; another seed another one."""
    mesh = capsule_mesh()
    a = sample_point_cloud(mesh, 2e-3, seed=3)
    b = sample_point_cloud(mesh, 2e-3, seed=3)
    c = sample_point_cloud(mesh, 2e-3, seed=4)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.points.shape != c.points.shape or not np.array_equal(a.points, c.points)


@pytest.mark.parametrize("spacing", [0.0, -1e-3])
def test_bad_spacing(spacing, tmp_path):
    """A spacing <= 0 raises InputError."""
    with pytest.raises(InputError, match="spacing"):
        sample_point_cloud(capsule_mesh(), spacing)
    with pytest.raises(InputError, match="spacing"):
        load_point_cloud(capsule_mesh(), spacing, cache_dir=tmp_path)


def test_queries_match_brute_force():
    """nearest and within_radius return what a brute-force search returns (up to ties within
    rounding: the KD-tree computes its distances otherwise)."""
    cloud = sample_point_cloud(capsule_mesh(), 2e-3)
    p = np.array([0.01, 0.005, 0.02])
    dist = np.linalg.norm(cloud.points - p, axis=1)
    assert_k_smallest(cloud.nearest(p, 50), dist, 50, DISTANCE_ATOL, ordered=True)
    within = cloud.within_radius(p, 0.006)
    assert_selection(within, dist, 0.006, DISTANCE_ATOL)
    assert np.all(np.diff(within) > 0)  # sorted
    assert cloud.nearest(p, 1).shape == (1,)
    assert cloud.nearest(np.stack([p, -p]), 5).shape == (2, 5)
    assert cloud.tree is cloud.tree  # built once


def test_transformed():
    """transformed() moves points and rotates normals by X_WO, RigidTransform or 4x4."""
    cloud = sample_point_cloud(capsule_mesh(), 3e-3)
    X_WO = RigidTransform(RollPitchYaw(0.3, -0.2, 1.0), [0.1, -0.2, 0.3])
    world = cloud.transformed(X_WO)
    np.testing.assert_allclose(world.points, (X_WO @ cloud.points.T).T, atol=1e-15)
    np.testing.assert_allclose(
        world.normals, (X_WO.rotation().matrix() @ cloud.normals.T).T, atol=1e-15
    )
    again = cloud.transformed(X_WO.GetAsMatrix4())
    np.testing.assert_array_equal(again.points, world.points)
    assert world.cloud_res == cloud.cloud_res


def test_shape_mismatch():
    """Points and normals of different shapes raise InputError."""
    with pytest.raises(InputError):
        ObjectPointCloud(np.zeros((3, 3)), np.zeros((2, 3)), 1e-3)


def test_cloud_cache(tmp_path):
    """The second load reads the cache (no new sample) and returns the same points."""
    mesh = capsule_mesh()
    before = cloud_module.build_count
    a = load_point_cloud(mesh, 2e-3, cache_dir=tmp_path)
    b = load_point_cloud(mesh, 2e-3, cache_dir=tmp_path)
    assert cloud_module.build_count == before + 1
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.normals, b.normals)
    assert len(list(tmp_path.glob("cloud_*.npz"))) == 1
