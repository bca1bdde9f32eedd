"""Convex pieces of the object for the MuJoCo engine: convex meshes as they are, CoACD otherwise, cached."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tolerances import DISTANCE_ATOL

from sipcc_drake.physics.coacd_pieces import (
    CoacdSettings,
    convex_pieces,
    pieces_key,
    sidecar_path,
    volume_hull_ratio,
)

REPO = Path(__file__).resolve().parents[2]
OBJECTS = REPO / "models" / "objects"


def _l_prism(path: Path, size: float = 0.02, height: float = 0.02) -> Path:
    """Write a closed L-shaped prism (non-convex: 3/3.5 of its hull's volume) as OBJ."""
    import trimesh

    poly = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], dtype=float) * size
    n = len(poly)
    vertices = np.vstack([np.c_[poly, np.zeros(n)], np.c_[poly, np.full(n, height)]])
    caps = [(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5)]
    faces = [(c, b, a) for a, b, c in caps] + [(a + n, b + n, c + n) for a, b, c in caps]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    assert mesh.is_watertight and mesh.volume > 0
    mesh.export(path)
    return path


def test_sphere_is_convex_and_its_own_piece(tmp_path):
    """The built-in sphere has the volume of its hull: one piece, its own mesh, no CoACD."""
    pieces = convex_pieces(OBJECTS / "sphere.obj", cache_dir=tmp_path, allow_decompose=False)
    assert pieces.convex and pieces.source == "convex" and len(pieces.pieces) == 1
    assert pieces.seconds == 0.0


def test_bowl_is_far_from_convex():
    """The thin-walled bowl encloses about 6 % of its hull's volume."""
    import trimesh

    mesh = trimesh.load(OBJECTS / "bowl.obj", force="mesh")
    assert volume_hull_ratio(mesh.vertices, mesh.faces) < 0.1


@pytest.mark.parametrize("name", ["bowl", "wineglass"])
def test_committed_pieces_match_the_meshes(tmp_path, name):
    """The committed sidecar of each non-convex built-in object answers the current mesh.

    With the default CoACD parameters, so a fresh machine needs no 15-min decomposition; it is a few
    hundred KB, and its pieces cover the surface, standing at most a few millimetres proud of it.
    """
    pieces = convex_pieces(OBJECTS / f"{name}.obj", cache_dir=tmp_path, allow_decompose=False)
    assert pieces.source == "sidecar" and not pieces.convex
    assert 20 < len(pieces.pieces) < 400
    assert sidecar_path(OBJECTS / f"{name}.obj").stat().st_size < 600_000
    # pieces lie on the object: at most a few millimetres proud of the surface, none missing
    assert pieces.fit["outside_max_m"] < 4e-3
    assert pieces.fit["uncovered_max_m"] < 1e-4


def test_coacd_splits_a_non_convex_mesh_and_caches_the_pieces(tmp_path):
    """An L prism is split into convex pieces whose hulls fill its volume, then read from the cache.

    The second call reads the cache (same pieces); with neither cache nor decomposition allowed a
    miss is a LookupError.
    """
    pytest.importorskip("coacd", reason="CoACD (pip coacd, extra 'physics') splits non-convex meshes")
    import trimesh

    mesh_path = _l_prism(tmp_path / "ell.obj")
    with pytest.raises(LookupError, match="make_coacd"):
        convex_pieces(mesh_path, cache_dir=tmp_path, allow_decompose=False)
    first = convex_pieces(mesh_path, cache_dir=tmp_path)
    assert first.source == "coacd" and not first.convex and len(first.pieces) >= 2
    hull_volume = sum(trimesh.convex.convex_hull(v).volume for v, _ in first.pieces)
    np.testing.assert_allclose(hull_volume, 3 * 0.02**2 * 0.02, rtol=0.05)
    assert first.fit["outside_max_m"] < 1e-3
    second = convex_pieces(mesh_path, cache_dir=tmp_path, allow_decompose=False)
    assert second.source == "cache" and second.key == first.key
    for (v1, f1), (v2, f2) in zip(first.pieces, second.pieces):
        np.testing.assert_allclose(v1, v2, rtol=0, atol=DISTANCE_ATOL)
        np.testing.assert_array_equal(f1, f2)  # vertex ids


def test_pieces_key_changes_with_the_parameters():
    """A different threshold (or mesh) is a different cache entry."""
    assert pieces_key("abc", CoacdSettings()) != pieces_key("abc", CoacdSettings(threshold=0.05))
    assert pieces_key("abc", CoacdSettings()) != pieces_key("abd", CoacdSettings())


def test_surface_prisms_follow_the_surface_and_stay_inside(tmp_path):
    """One prism per triangle, its outer face the triangle itself and its inner face inside the solid.

    The inner vertices lie inside by at least 5 % of their depth, and the depths respect the settings.
    """
    import igl

    from sipcc_drake.geometry import load_mesh
    from sipcc_drake.physics.mujoco_surface_prisms import SurfacePrismSettings, surface_prisms

    mesh_path = _l_prism(tmp_path / "ell.obj")
    settings = SurfacePrismSettings(max_depth_m=0.004)
    pieces = surface_prisms(mesh_path, settings, cache_dir=tmp_path)
    mesh = load_mesh(mesh_path, cache_dir=tmp_path)
    assert not pieces.convex and len(pieces.pieces) == len(mesh.faces)
    prisms = np.stack([v for v, _ in pieces.pieces])
    np.testing.assert_allclose(prisms[:, :3], np.asarray(mesh.vertices)[np.asarray(mesh.faces)],
                               rtol=0, atol=DISTANCE_ATOL)
    inner = prisms[:, 3:].reshape(-1, 3)
    depth = np.linalg.norm(prisms[:, :3] - prisms[:, 3:], axis=2).ravel()
    signed = igl.signed_distance(inner, np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))[0]
    assert (signed <= -0.05 * depth + 1e-12).all()
    assert depth.max() <= 0.004 + 1e-12 and depth.min() > 0.0
    again = surface_prisms(mesh_path, settings, cache_dir=tmp_path)
    assert again.source == "prisms (cache)"
    np.testing.assert_allclose(np.stack([v for v, _ in again.pieces]), prisms, rtol=0, atol=DISTANCE_ATOL)
