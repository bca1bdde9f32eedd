"""Tests of load_mesh's on-disk parse cache: hits, invalidation, bad entries, same results."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import trimesh
from geometry_helpers import WINEGLASS_OBJ, box_mesh, capsule_mesh

from sipcc_drake.errors import MeshError
from sipcc_drake.geometry import mesh_io
from sipcc_drake.geometry.mesh_io import check_mesh, load_mesh, mesh_digest
from sipcc_drake.geometry.point_cloud import sample_point_cloud
from sipcc_drake.geometry.sdf import SignedDistanceField


def _entries(cache):
    return sorted(cache.glob("mesh_*.npz"))


def _no_parse(monkeypatch):
    def fail(path):
        raise AssertionError(f"{path} parsed although its cache entry exists")

    monkeypatch.setattr(mesh_io, "_parse", fail)


def test_warm_load_equals_parse_without_parsing(tmp_path, monkeypatch):
    """A second load comes from the cache entry (no parse) with bit-identical vertices and faces."""
    cache = tmp_path / "cache"
    cold = load_mesh(WINEGLASS_OBJ, cache_dir=cache)
    assert len(_entries(cache)) == 1
    parsed = trimesh.load(str(WINEGLASS_OBJ), force="mesh", process=True)
    _no_parse(monkeypatch)
    warm = load_mesh(WINEGLASS_OBJ, cache_dir=cache)
    for mesh in (cold, warm):
        assert np.array_equal(mesh.vertices, parsed.vertices) and mesh.vertices.dtype == np.float64
        assert np.array_equal(mesh.faces, parsed.faces) and mesh.faces.dtype == np.int64
    assert mesh_digest(warm) == mesh_digest(parsed)
    assert warm.volume == parsed.volume


def test_warm_mesh_gives_same_cloud_and_sdf(tmp_path):
    """Point cloud and SDF built from a cached mesh equal those of the freshly parsed file."""
    path = tmp_path / "capsule.obj"
    capsule_mesh().export(path)
    cache = tmp_path / "cache"
    fresh = load_mesh(path, cache_dir=cache)
    warm = load_mesh(path, cache_dir=cache)
    a, b = sample_point_cloud(fresh, 0.004, seed=3), sample_point_cloud(warm, 0.004, seed=3)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.normals, b.normals)
    fa, fb = SignedDistanceField.from_mesh(fresh, 0.004), SignedDistanceField.from_mesh(warm, 0.004)
    assert np.array_equal(fa.values, fb.values) and np.array_equal(fa.origin, fb.origin)


def test_edited_file_invalidates_entry(tmp_path, monkeypatch):
    """Changing the file's contents makes load_mesh parse it again and return the new mesh."""
    path = tmp_path / "part.obj"
    cache = tmp_path / "cache"
    box_mesh().export(path)
    first = load_mesh(path, cache_dir=cache)
    bigger = box_mesh()
    bigger.apply_scale(2.0)
    bigger.export(path)  # same name, same size class, new contents
    second = load_mesh(path, cache_dir=cache)
    assert second.volume == pytest.approx(8.0 * first.volume, rel=1e-9)
    assert len(_entries(cache)) == 2
    _no_parse(monkeypatch)  # both versions are now cached
    box_mesh().export(path)
    assert np.array_equal(load_mesh(path, cache_dir=cache).vertices, first.vertices)


def test_corrupt_entry_is_rebuilt(tmp_path, caplog):
    """An unreadable or inconsistent cache entry is parsed again (with a warning), not fatal."""
    path = tmp_path / "capsule.obj"
    capsule_mesh().export(path)
    cache = tmp_path / "cache"
    good = load_mesh(path, cache_dir=cache)
    (entry,) = _entries(cache)
    entry.write_bytes(b"not a zip")
    with caplog.at_level(logging.WARNING):
        again = load_mesh(path, cache_dir=cache)
    assert np.array_equal(again.vertices, good.vertices)
    arrays = dict(np.load(entry))
    arrays["vertices"] = arrays["vertices"] + 1e-3  # arrays no longer match the stored digest
    np.savez(entry, **arrays)
    assert np.array_equal(load_mesh(path, cache_dir=cache).vertices, good.vertices)
    assert "unreadable" in caplog.text or "unusable" in caplog.text


def test_unwritable_cache_still_loads(tmp_path, caplog):
    """A cache directory that cannot be created only costs a warning."""
    path = tmp_path / "box.obj"
    box_mesh().export(path)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with caplog.at_level(logging.WARNING):
        mesh = load_mesh(path, cache_dir=blocker / "cache")
    assert mesh.is_watertight
    assert "cannot be written" in caplog.text


def test_cached_checks_still_apply(tmp_path, monkeypatch, caplog):
    """From the cache, an open mesh still raises and an inward one is flipped (or raises) again."""
    cache = tmp_path / "cache"
    box = box_mesh()
    open_path, inward_path = tmp_path / "open.obj", tmp_path / "inward.obj"
    trimesh.Trimesh(box.vertices, box.faces[:-1], process=False).export(open_path)
    trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False).export(inward_path)
    with pytest.raises(MeshError, match="watertight"):
        load_mesh(open_path, cache_dir=cache)
    first_flip = load_mesh(inward_path, cache_dir=cache)
    _no_parse(monkeypatch)
    with pytest.raises(MeshError, match="watertight"):
        load_mesh(open_path, cache_dir=cache)
    assert len(load_mesh(open_path, require_watertight=False, cache_dir=cache).faces) == len(box.faces) - 1
    with caplog.at_level(logging.WARNING):
        flipped = load_mesh(inward_path, cache_dir=cache)
    assert "flipping" in caplog.text
    assert flipped.volume > 0 and np.array_equal(flipped.faces, first_flip.faces)
    with pytest.raises(MeshError, match="wound inward"):
        load_mesh(inward_path, flip_inward=False, cache_dir=cache)


def test_check_mesh_rechecks_an_edited_mesh(tmp_path):
    """A loaded mesh passes check_mesh as is; after its faces change it is checked again."""
    path = tmp_path / "box.obj"
    box_mesh().export(path)
    mesh = load_mesh(path, cache_dir=tmp_path / "cache")
    assert check_mesh(mesh) is mesh
    copy = mesh.copy()
    copy.faces = copy.faces[:-1]
    with pytest.raises(MeshError, match="watertight"):
        check_mesh(copy)


def test_mesh_digest_from_cache_matches_load_mesh(tmp_path, monkeypatch):
    """load_mesh_digest equals mesh_digest(load_mesh(...)) cold and warm (closed, open, inward),
    raises the same errors, and a warm one builds no mesh for a mesh needing no flip."""
    cache = tmp_path / "cache"
    box = box_mesh()
    paths = {"closed": tmp_path / "closed.obj", "open": tmp_path / "open.obj", "inward": tmp_path / "in.obj"}
    box.export(paths["closed"])
    trimesh.Trimesh(box.vertices, box.faces[:-1], process=False).export(paths["open"])
    trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False).export(paths["inward"])
    cases = [("closed", {}), ("open", {"require_watertight": False}), ("inward", {})]
    cold = {name: mesh_io.load_mesh_digest(paths[name], cache_dir=cache, **kw) for name, kw in cases}
    for name, kw in cases:
        assert cold[name] == mesh_digest(load_mesh(paths[name], cache_dir=cache, **kw))
    assert cold["inward"] != mesh_digest(trimesh.load(str(paths["inward"]), force="mesh"))  # the flipped one
    _no_parse(monkeypatch)
    monkeypatch.setattr(mesh_io, "load_mesh", lambda *a, **k: pytest.fail("built a mesh"))
    for name, kw in cases[:2]:
        assert mesh_io.load_mesh_digest(paths[name], cache_dir=cache, **kw) == cold[name]
    with pytest.raises(MeshError, match="watertight"):
        mesh_io.load_mesh_digest(paths["open"], cache_dir=cache)
    with pytest.raises(MeshError, match="wound inward"):
        mesh_io.load_mesh_digest(paths["inward"], flip_inward=False, cache_dir=cache)
    assert mesh_io.trimesh_version() == trimesh.__version__


def test_mesh_identity_keys_a_file_and_its_mesh_alike(tmp_path):
    """A mesh file and the mesh loaded from it have one digest; the file gives no mesh (the cache
    key needs none), an inward-wound mesh comes back flipped and keyed as flipped."""
    cache = tmp_path / "cache"
    path = tmp_path / "box.obj"
    box_mesh().export(path)
    mesh, name, digest = mesh_io.mesh_identity(path, cache)
    assert mesh is None and name == str(path)
    loaded, loaded_name, loaded_digest = mesh_io.mesh_identity(load_mesh(path, cache_dir=cache))
    assert loaded is not None and loaded_name == "mesh" and loaded_digest == digest
    inward = trimesh.Trimesh(box_mesh().vertices, box_mesh().faces[:, ::-1], process=False)
    flipped, _, flipped_digest = mesh_io.mesh_identity(inward)
    assert flipped_digest == mesh_digest(flipped) != mesh_digest(inward)


def test_cloud_and_sdf_by_path_need_no_mesh_when_warm(tmp_path, monkeypatch):
    """A point cloud and an SDF asked for by path come from their cache entries (equal to the
    ones built from the mesh) without the mesh being parsed or built."""
    from sipcc_drake.geometry.point_cloud import load_point_cloud
    from sipcc_drake.geometry.sdf import load_signed_distance_field

    path = tmp_path / "capsule.obj"
    capsule_mesh().export(path)
    cache = tmp_path / "cache"
    mesh = load_mesh(path, cache_dir=cache)
    cloud = load_point_cloud(mesh, 0.004, seed=1, cache_dir=cache)
    sdf = load_signed_distance_field(mesh, 0.004, cache_dir=cache)
    _no_parse(monkeypatch)
    monkeypatch.setattr(mesh_io, "load_mesh", lambda *a, **k: pytest.fail("built a mesh"))
    warm_cloud = load_point_cloud(path, 0.004, seed=1, cache_dir=cache)
    warm_sdf = load_signed_distance_field(path, 0.004, cache_dir=cache)
    assert np.array_equal(warm_cloud.points, cloud.points)
    assert np.array_equal(warm_cloud.normals, cloud.normals)
    assert np.array_equal(warm_sdf.values, sdf.values) and warm_sdf.digest == sdf.digest
