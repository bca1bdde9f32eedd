"""Loading closed triangle meshes (OBJ, STL, PLY) for signed distance fields and point clouds.

Everything downstream (the SDF sign, outward normals, the point cloud) relies on a
closed, outward-wound mesh, so this module checks that once, at load time.
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import numpy as np
import trimesh

from sipcc_drake.errors import MeshError

logger = logging.getLogger(__name__)

#: File suffixes load_mesh accepts (lower case).
SUPPORTED_SUFFIXES = (".obj", ".stl", ".ply")


def load_mesh(path: str | Path, *, require_watertight: bool = True) -> trimesh.Trimesh:
    """Load one triangle mesh, in the file's own frame and units (metres expected).

    Multi-part files are concatenated. Faces wound inward (negative enclosed volume) are
    flipped with a warning. Raises MeshError for a missing file, an unsupported suffix,
    an unreadable or empty file, a mesh that is not watertight (if require_watertight),
    or a mesh of zero volume.
    """
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"mesh file {str(path)!r} does not exist (or is not a file)")
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise MeshError(
            f"mesh file {str(path)!r} has unsupported suffix {path.suffix!r}; "
            f"accepted: {', '.join(SUPPORTED_SUFFIXES)}"
        )
    try:
        loaded = trimesh.load(str(path), force="mesh", process=True)
    except Exception as e:  # trimesh raises many types on bad files
        raise MeshError(f"mesh file {str(path)!r} could not be read: {e}") from e
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(f"mesh file {str(path)!r} contains no triangles")
    return check_mesh(loaded, name=str(path), require_watertight=require_watertight)


def check_mesh(
    mesh: trimesh.Trimesh, *, name: str = "mesh", require_watertight: bool = True
) -> trimesh.Trimesh:
    """Check (and if needed, re-orient) an in-memory mesh the way load_mesh does.

    Returns the mesh itself, or a copy with flipped faces when it was wound inward.
    """
    if len(mesh.faces) == 0:
        raise MeshError(f"{name}: mesh has no triangles")
    if require_watertight and not mesh.is_watertight:
        raise MeshError(
            f"{name}: mesh is not watertight (closed, every edge shared by exactly two faces); "
            "a signed distance needs a closed surface: repair it or pass require_watertight=False"
        )
    if not mesh.is_watertight:
        return mesh
    if not mesh.is_winding_consistent:
        raise MeshError(f"{name}: mesh faces are not consistently wound; fix the winding")
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh divides by the volume
        volume = float(mesh.volume)
    scale = float(np.max(mesh.extents)) if len(mesh.vertices) else 0.0
    if scale == 0.0 or abs(volume) <= 1e-9 * scale**3:
        raise MeshError(f"{name}: mesh encloses zero volume ({volume:g} m^3)")
    if volume < 0.0:
        logger.warning("%s: faces wound inward (volume %.3g m^3); flipping them", name, volume)
        mesh = mesh.copy()
        mesh.invert()
    return mesh


def mesh_digest(mesh: trimesh.Trimesh) -> str:
    """Return the sha256 hex digest of the float64 vertices and int64 faces (a cache key)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()
