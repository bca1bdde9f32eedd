"""A geometry cache that cannot be written costs time, never the run (sipcc_drake.geometry.cache).

Running as root, a chmod'ed read-only folder is still writable, so the folder here is a regular
file, or the write itself is made to fail.
"""

from __future__ import annotations

import errno
import logging

import numpy as np
import pytest
import trimesh
from geometry_helpers import box_mesh

from sipcc_drake.geometry import cache
from sipcc_drake.geometry.point_cloud import load_point_cloud
from sipcc_drake.geometry.sdf import load_signed_distance_field
from sipcc_drake.models import resolve_object


@pytest.fixture(autouse=True)
def fresh_warnings(monkeypatch):
    """Each test starts with no folder remembered as unwritable."""
    monkeypatch.setattr(cache, "_unwritable", set())


def _cache_warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records
            if r.levelno >= logging.WARNING and "geometry cache" in r.getMessage()]


@pytest.fixture
def box_obj(tmp_path):
    path = tmp_path / "box.obj"
    box_mesh().export(path)
    return path


def test_cache_that_is_a_file_warns_once_and_builds(tmp_path, box_obj, caplog):
    """With the cache path a regular file, mesh, cloud and SDF are all built, one warning names
    the folder and says it is a file, and nothing is written there."""
    blocker = tmp_path / "cache"
    blocker.write_text("not a folder")
    with caplog.at_level(logging.INFO):
        cloud = load_point_cloud(box_obj, 4e-3, cache_dir=blocker)
        sdf = load_signed_distance_field(box_obj, 4e-3, cache_dir=blocker)
        again = load_point_cloud(box_obj, 4e-3, cache_dir=blocker)
    assert len(cloud) > 100 and sdf.values.size > 100
    np.testing.assert_allclose(again.points, cloud.points, atol=0)  # same seed, same samples
    warnings = _cache_warnings(caplog)
    assert len(warnings) == 1, warnings
    assert str(blocker) in warnings[0] and "file, not a folder" in warnings[0]
    assert blocker.read_text() == "not a folder"


def test_failing_write_warns_with_its_reason(tmp_path, box_obj, monkeypatch, caplog):
    """A write the disk refuses (here: full) is one warning with the system's reason; the cloud
    and SDF still come back, and no entry is left behind."""
    folder = tmp_path / "cache"

    def full(path, **arrays):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(cache, "save_npz_atomic", full)
    with caplog.at_level(logging.WARNING):
        load_point_cloud(box_obj, 4e-3, cache_dir=folder)
        load_signed_distance_field(box_obj, 4e-3, cache_dir=folder)
    warnings = _cache_warnings(caplog)
    assert len(warnings) == 1 and "No space left on device" in warnings[0] and str(folder) in warnings[0]
    assert not list(folder.glob("*.npz"))


def test_permission_denied_write_warns(tmp_path, box_obj, monkeypatch, caplog):
    """PermissionError (a read-only folder for an ordinary user) is handled the same way."""
    def denied(path, **arrays):
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(cache, "save_npz_atomic", denied)
    with caplog.at_level(logging.WARNING):
        load_signed_distance_field(box_obj, 4e-3, cache_dir=tmp_path / "ro")
    assert "Permission denied" in _cache_warnings(caplog)[0]


def test_unsearchable_folder_reads_as_empty(tmp_path, monkeypatch):
    """A cache folder whose entries cannot even be looked at (is_file raising) reads as a miss."""
    def refuse(self):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(cache.Path, "is_file", refuse)
    assert cache.try_load_npz(tmp_path / "x" / "entry.npz") is None


def test_stl_object_with_unwritable_cache_gets_a_private_obj(tmp_path, monkeypatch, caplog):
    """A bare STL needs an OBJ copy for Drake; with the cache a file, the copy goes to a folder
    of the process's own instead, and the object still resolves."""
    blocker = tmp_path / "cache"
    blocker.write_text("x")
    monkeypatch.setenv("SIPCC_DRAKE_CACHE", str(blocker))
    stl = tmp_path / "box.stl"
    trimesh.creation.box(extents=[0.05, 0.05, 0.05]).export(stl)
    with caplog.at_level(logging.WARNING):
        obj = resolve_object(stl, mass=1.0, cache_dir=blocker)
    assert obj.mesh_path.is_file() and obj.mesh_path.suffix == ".obj"
    assert obj.mesh_path.parent == cache.scratch_dir()
    assert _cache_warnings(caplog)
