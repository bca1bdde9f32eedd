"""OBJ copies of meshes Drake cannot read as they are (.stl, .ply), kept in the geometry cache."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from sipcc_drake.errors import MeshError
from sipcc_drake.geometry.cache import default_cache_dir


def obj_copy(path: Path) -> Path:
    """Return an .obj with the mesh of path (any format trimesh reads), converted once, cached by content."""
    import trimesh

    path = Path(path)
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:24]
    except OSError as e:
        raise MeshError(f"cannot read mesh {path}: {e}") from e
    target = default_cache_dir() / "physics_obj" / f"{path.stem}_{digest}.obj"
    if target.is_file():
        return target
    try:
        mesh = trimesh.load(str(path), force="mesh", process=True)
    except Exception as e:  # trimesh raises many kinds
        raise MeshError(f"cannot read mesh {path}: {e}") from e
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".obj")
    os.close(fd)
    mesh.export(tmp, file_type="obj")
    os.replace(tmp, target)
    return target
