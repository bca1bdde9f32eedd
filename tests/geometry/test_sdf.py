"""Tests of sipcc_drake.geometry.sdf: values, signs, gradients, far field, cache."""

from __future__ import annotations

import os

import numpy as np
import pytest
import trimesh
from geometry_helpers import MESHES, away_from_cell_faces, capsule_mesh
from tolerances import DISTANCE_ATOL

from sipcc_drake.errors import InputError, MeshError
from sipcc_drake.geometry import SignedDistanceField, load_signed_distance_field
from sipcc_drake.geometry import sdf as sdf_module

RESOLUTION = 1.5e-3


@pytest.fixture(scope="module", params=sorted(MESHES))
def mesh_and_sdf(request):
    mesh = MESHES[request.param]()
    return mesh, SignedDistanceField.from_mesh(mesh, RESOLUTION)


def exact_signed_distance(mesh, points):
    """Exact signed distance, negative inside (trimesh's is positive inside)."""
    return -trimesh.proximity.signed_distance(mesh, points)


def test_values_match_exact_distance(mesh_and_sdf):
    """Inside the grid, values are within one voxel diagonal of the exact signed distance."""
    mesh, sdf = mesh_and_sdf
    rng = np.random.default_rng(0)
    p = rng.uniform(sdf.lower, sdf.upper, size=(500, 3))
    err = np.abs(sdf.distance(p) - exact_signed_distance(mesh, p))
    assert err.max() < np.sqrt(3) * sdf.spacing
    assert np.median(err) < 0.05 * sdf.spacing  # far better than the bound in practice


def test_signs_inside_and_outside(mesh_and_sdf):
    """Points clearly inside are negative, clearly outside positive."""
    mesh, sdf = mesh_and_sdf
    rng = np.random.default_rng(1)
    p = rng.uniform(sdf.lower, sdf.upper, size=(2000, 3))
    exact = exact_signed_distance(mesh, p)
    clear = np.abs(exact) > 2 * sdf.spacing
    d = sdf.distance(p[clear])
    assert np.array_equal(d < 0, exact[clear] < 0)
    assert (exact[clear] < 0).sum() > 20 and (exact[clear] > 0).sum() > 20


def test_gradient_matches_finite_differences(mesh_and_sdf):
    """Inside grid cells, the analytic gradient equals central differences of distance()."""
    _, sdf = mesh_and_sdf
    rng = np.random.default_rng(2)
    p = rng.uniform(sdf.lower, sdf.upper, size=(3000, 3))
    p = p[away_from_cell_faces(sdf, p)][:500]
    _, g = sdf.distance_and_gradient(p)
    h = 1e-3 * sdf.spacing
    fd = np.column_stack(
        [(sdf.distance(p + h * e) - sdf.distance(p - h * e)) / (2 * h) for e in np.eye(3)]
    )
    np.testing.assert_allclose(g, fd, atol=1e-6)


def test_gradient_is_near_unit_away_from_surface_features(mesh_and_sdf):
    """Near the surface of a smooth mesh the gradient has unit length (a distance field)."""
    mesh, sdf = mesh_and_sdf
    rng = np.random.default_rng(3)
    surface = mesh.sample(300)
    p = surface + rng.normal(scale=2e-3, size=surface.shape)
    _, g = sdf.distance_and_gradient(p)
    assert np.median(np.linalg.norm(g, axis=1)) == pytest.approx(1.0, abs=0.05)


def test_distance_and_gradient_agree_with_distance(mesh_and_sdf):
    """distance_and_gradient returns distance's values (to rounding), inside and outside the grid."""
    _, sdf = mesh_and_sdf
    rng = np.random.default_rng(4)
    p = rng.uniform(sdf.lower - 0.05, sdf.upper + 0.05, size=(1000, 3))
    d, g = sdf.distance_and_gradient(p)
    assert d.shape == (1000,) and g.shape == (1000, 3)
    np.testing.assert_allclose(d, sdf.distance(p), rtol=0, atol=DISTANCE_ATOL)


def test_outside_grid_is_positive_lower_bound(mesh_and_sdf):
    """Beyond the grid the value is positive and never above the true distance."""
    mesh, sdf = mesh_and_sdf
    rng = np.random.default_rng(5)
    p = rng.uniform(sdf.lower - 0.06, sdf.upper + 0.06, size=(3000, 3))
    outside = np.any((p < sdf.lower) | (p > sdf.upper), axis=1)
    p = p[outside][:400]
    d = sdf.distance(p)
    exact = exact_signed_distance(mesh, p)
    assert np.all(d > 0)
    # up to the interpolation error at the grid boundary (trilinear overestimates a convex field)
    assert np.all(d <= exact + 0.02 * sdf.spacing)
    assert np.median(d / exact) > 0.6  # a useful bound, not just "positive"


def test_outside_grid_gradient_points_away(mesh_and_sdf):
    """Beyond the grid the gradient points away from the mesh and matches finite differences."""
    mesh, sdf = mesh_and_sdf
    rng = np.random.default_rng(6)
    p = rng.uniform(sdf.lower - 0.06, sdf.upper + 0.06, size=(3000, 3))
    p = p[np.all(np.abs(p - sdf.center) > 0, axis=1)]
    outside = np.any((p < sdf.lower - 1e-4) | (p > sdf.upper + 1e-4), axis=1)
    p = p[outside][:500]
    _, g = sdf.distance_and_gradient(p)
    closest, _, _ = trimesh.proximity.closest_point(mesh, p)
    away = np.einsum("ij,ij->i", g, p - closest)
    assert np.all(away > 0)
    h = 1e-7
    fd = np.column_stack(
        [(sdf.distance(p + h * e) - sdf.distance(p - h * e)) / (2 * h) for e in np.eye(3)]
    )
    ok = np.all(np.abs(g - fd) < 1e-5, axis=1)
    assert ok.mean() > 0.97  # except points on a kink of the max() or a cell face


def test_continuous_across_grid_boundary():
    """Values just inside and just outside the grid boundary agree."""
    sdf = SignedDistanceField.from_mesh(capsule_mesh(), RESOLUTION)
    rng = np.random.default_rng(7)
    p = rng.uniform(sdf.lower, sdf.upper, size=(200, 3))
    p[:, 0] = sdf.upper[0]
    d_in = sdf.distance(p - [1e-9, 0, 0])
    d_out = sdf.distance(p + [1e-9, 0, 0])
    np.testing.assert_allclose(d_in, d_out, atol=1e-8)


def test_grid_covers_default_margin():
    """The grid extends max(4 voxels, 5 mm) beyond the mesh bounding box."""
    mesh = capsule_mesh()
    sdf = SignedDistanceField.from_mesh(mesh, RESOLUTION)
    margin = max(4 * RESOLUTION, 5e-3)
    assert np.all(sdf.lower <= mesh.bounds[0] - margin + 1e-12)
    assert np.all(sdf.upper >= mesh.bounds[1] + margin - 1e-12)
    assert sdf.values.dtype == np.float32


@pytest.mark.parametrize("resolution", [0.0, -1e-3, float("nan")])
def test_bad_resolution(resolution, tmp_path):
    """A resolution <= 0 (or NaN) raises InputError, on build and on load."""
    with pytest.raises(InputError, match="resolution"):
        SignedDistanceField.from_mesh(capsule_mesh(), resolution)
    with pytest.raises(InputError, match="resolution"):
        load_signed_distance_field(capsule_mesh(), resolution, cache_dir=tmp_path)


def test_non_watertight_mesh_rejected():
    """Building from an open mesh raises MeshError."""
    mesh = capsule_mesh()
    open_mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[:-3], process=False)
    with pytest.raises(MeshError, match="watertight"):
        SignedDistanceField.from_mesh(open_mesh, RESOLUTION)


def test_cache_reuse(tmp_path):
    """The second load of the same mesh reads the cached file instead of building."""
    mesh = capsule_mesh()
    before = sdf_module.build_count
    a = load_signed_distance_field(mesh, 2e-3, cache_dir=tmp_path)
    assert sdf_module.build_count == before + 1
    (path,) = tmp_path.glob("sdf_*.npz")
    mtime = path.stat().st_mtime_ns
    b = load_signed_distance_field(mesh, 2e-3, cache_dir=tmp_path)
    assert sdf_module.build_count == before + 1
    assert path.stat().st_mtime_ns == mtime
    # b is the array a stored and read back (no arithmetic between them): equal to the bit
    np.testing.assert_array_equal(a.values, b.values)
    assert b.shape == a.shape and b.spacing == a.spacing
    # another resolution is another entry
    load_signed_distance_field(mesh, 2.5e-3, cache_dir=tmp_path)
    assert sdf_module.build_count == before + 2
    assert len(list(tmp_path.glob("sdf_*.npz"))) == 2


def test_cache_from_path(tmp_path):
    """Loading by file path caches under the mesh content, shared with the in-memory mesh."""
    mesh = capsule_mesh()
    path = tmp_path / "capsule.obj"
    mesh.export(path)
    cache = tmp_path / "cache"
    load_signed_distance_field(path, 2e-3, cache_dir=cache)
    before = sdf_module.build_count
    load_signed_distance_field(path, 2e-3, cache_dir=cache)
    assert sdf_module.build_count == before


def test_cache_env_override(tmp_path, monkeypatch):
    """$SIPCC_DRAKE_CACHE, else $XDG_CACHE_HOME/sipcc_drake, decides where the cache goes."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("SIPCC_DRAKE_CACHE", raising=False)
    load_signed_distance_field(capsule_mesh(), 3e-3)
    assert list((tmp_path / "xdg" / "sipcc_drake").glob("sdf_*.npz"))
    monkeypatch.setenv("SIPCC_DRAKE_CACHE", str(tmp_path / "env"))
    load_signed_distance_field(capsule_mesh(), 3e-3)
    assert list((tmp_path / "env").glob("sdf_*.npz"))


def test_corrupt_cache_is_rebuilt(tmp_path):
    """An unreadable cache file is rebuilt, not an error."""
    mesh = capsule_mesh()
    load_signed_distance_field(mesh, 3e-3, cache_dir=tmp_path)
    (path,) = tmp_path.glob("sdf_*.npz")
    path.write_bytes(b"not a zip")
    before = sdf_module.build_count
    sdf = load_signed_distance_field(mesh, 3e-3, cache_dir=tmp_path)
    assert sdf_module.build_count == before + 1
    assert sdf.distance(np.zeros((1, 3)))[0] < 0
    assert os.path.getsize(path) > 100
