"""Tests of sipcc_drake.geometry.mesh_io: loading, checks, digests."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import trimesh
from geometry_helpers import box_mesh, capsule_mesh

from sipcc_drake.errors import MeshError, SipccError
from sipcc_drake.geometry import check_mesh, load_mesh, mesh_digest


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply"])
def test_load_supported_formats(tmp_path, suffix):
    """OBJ, STL and PLY files load as the same closed mesh (same volume)."""
    mesh = capsule_mesh()
    path = tmp_path / f"capsule{suffix}"
    mesh.export(path)
    loaded = load_mesh(path)
    assert loaded.is_watertight
    assert loaded.volume == pytest.approx(mesh.volume, rel=1e-6)


def test_missing_file(tmp_path):
    """A missing file raises MeshError naming the path."""
    with pytest.raises(MeshError, match="does not exist"):
        load_mesh(tmp_path / "nope.obj")


def test_unsupported_suffix(tmp_path):
    """An unsupported suffix raises MeshError listing the accepted ones."""
    path = tmp_path / "mesh.dae"
    path.write_text("x")
    with pytest.raises(MeshError, match=r"\.obj"):
        load_mesh(path)


def test_not_watertight(tmp_path):
    """A mesh with a hole raises MeshError unless require_watertight=False."""
    mesh = box_mesh()
    open_mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[:-1], process=False)
    path = tmp_path / "open.obj"
    open_mesh.export(path)
    with pytest.raises(MeshError, match="watertight"):
        load_mesh(path)
    assert len(load_mesh(path, require_watertight=False).faces) == len(mesh.faces) - 1


def test_garbage_file(tmp_path):
    """An unreadable file raises MeshError (a SipccError), not a backend exception."""
    path = tmp_path / "bad.stl"
    path.write_bytes(b"\x00\x01garbage")
    with pytest.raises(SipccError):
        load_mesh(path)


def test_inverted_winding_is_flipped(tmp_path, caplog):
    """Inward-wound faces are flipped (positive volume) with a warning."""
    mesh = capsule_mesh()
    inverted = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False)
    assert inverted.volume < 0
    path = tmp_path / "inverted.obj"
    inverted.export(path)
    with caplog.at_level(logging.WARNING):
        loaded = load_mesh(path)
    assert loaded.volume == pytest.approx(mesh.volume, rel=1e-6)
    assert "flipping" in caplog.text


def test_digest_tracks_content():
    """The digest is equal for equal meshes and changes when a vertex moves."""
    a, b = box_mesh(), box_mesh()
    assert mesh_digest(a) == mesh_digest(b)
    b.vertices = np.asarray(b.vertices) + [1e-9, 0.0, 0.0]
    assert mesh_digest(a) != mesh_digest(b)


def test_zero_volume(tmp_path):
    """A closed but flat mesh (coplanar tetrahedron) raises MeshError for zero volume."""
    vertices = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0.01, 0.01, 0]], dtype=float)
    faces = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    flat = trimesh.Trimesh(vertices, faces, process=False)
    if not flat.is_watertight:
        pytest.skip("trimesh does not see this tetrahedron as closed")
    with pytest.raises(MeshError, match="zero volume"):
        check_mesh(flat, name="flat")
