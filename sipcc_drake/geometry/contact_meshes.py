"""Closed OBJ files for the collision geometry of robot links, as their SDFs need them.

A link's contact geometry must be a closed, outward-wound triangle mesh in the geometry frame
G, in metres (mesh_io). Robot descriptions give other things: a mesh in millimetres with
``scale="0.001"`` (or mirrored, ``scale="1 -1 1"``), an STL or PLY file, a mesh with holes, or
a primitive (box, sphere, cylinder, capsule). contact_mesh_file turns each into such a file:

- an OBJ file at scale 1 that is already closed is used as it is (its SDF and cache keys do
  not change);
- otherwise the mesh is loaded (trimesh), scaled (a mirroring scale re-winds the faces),
  and, if not watertight, repaired (holes filled, normals fixed) or, if that fails, replaced
  by its convex hull, with a one-line warning naming the link; the result is written as OBJ
  in the cache (meshes/contact-<key>.obj, keyed by the file's bytes, the scale and
  CONTACT_MESH_VERSION);
- a primitive becomes a tessellated mesh (spheres: icosphere with 2,562 vertices, cylinders
  and capsules: 64 sections; the chord error is about 1e-3 of the radius), cached likewise.

Other shapes (half-spaces, ellipsoids) return None: the caller warns that they are not used.
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sipcc_drake.errors import MeshError
from sipcc_drake.geometry import cache
from sipcc_drake.geometry.mesh_io import load_mesh_digest, trimesh_version

if TYPE_CHECKING:
    import trimesh

logger = logging.getLogger(__name__)

#: Bump when what contact_mesh_file writes for the same input changes.
CONTACT_MESH_VERSION = 1

#: Primitive kinds contact_mesh_file tessellates, and their parameters (metres).
PRIMITIVES = ("box", "sphere", "cylinder", "capsule")

_SPHERE_SUBDIVISIONS = 4
_SECTIONS = 64


def contact_mesh_file(
    *,
    link: str,
    mesh_path: str | Path | None = None,
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
    primitive: tuple[str, tuple[float, ...]] | None = None,
    cache_dir: str | Path | None = None,
    source_name: str | None = None,
) -> Path:
    """A closed, outward-wound OBJ of one collision geometry, in its frame G, metres.

    link: the body (and geometry) name the warnings name. Give either mesh_path (with its
    per-axis scale) or primitive = (kind, dimensions): ("box", (x, y, z)), ("sphere", (r,)),
    ("cylinder", (r, length)), ("capsule", (r, length)). source_name: the file the warnings
    name (default mesh_path; the description's own file when mesh_path is a converted copy).
    MeshError for a mesh that cannot be read or closed at all.
    """
    if primitive is not None:
        kind, dims = primitive
        key = cache.cache_key("primitive", kind, tuple(float(d) for d in dims), _SPHERE_SUBDIVISIONS,
                              _SECTIONS, CONTACT_MESH_VERSION)
        out = _out_path(cache_dir, f"contact-{kind}-{key}.obj")
        if not out.is_file():
            out = _write(_primitive_mesh(kind, dims), out)
        return out
    if mesh_path is None:
        raise MeshError(f"link {link!r}: contact_mesh_file needs a mesh_path or a primitive")
    path = Path(mesh_path)
    scale = tuple(float(s) for s in scale)
    if path.suffix.lower() == ".obj" and np.allclose(scale, 1.0, rtol=0.0, atol=1e-12):
        try:
            load_mesh_digest(path, cache_dir=cache_dir)  # closed (and cached): used as it is
            return path
        except MeshError as e:
            if "watertight" not in str(e) and "wound" not in str(e):
                raise
    if not path.is_file():
        raise MeshError(f"link {link!r}: mesh file {str(path)!r} does not exist (or is not a file)")
    content = hashlib.sha256(path.read_bytes()).hexdigest()
    key = cache.cache_key("contact", content, path.suffix.lower(), scale, trimesh_version(),
                          CONTACT_MESH_VERSION)
    out = _out_path(cache_dir, f"contact-{path.stem}-{key}.obj")
    note = out.with_suffix(".repair.txt")  # what was done to close it: warned again on every use
    name = source_name or str(path)
    if out.is_file():
        if note.is_file():
            _warn_repair(link, name, note.read_text().strip())
        return out
    mesh, repair = _closed_mesh(path, scale, link, name)
    if repair is not None:
        _warn_repair(link, name, repair)
        try:
            note.parent.mkdir(parents=True, exist_ok=True)
            note.write_text(repair)
        except OSError:
            pass  # the warning is given now; a later run without the note only misses repeating it
    return _write(mesh, out)


def _warn_repair(link: str, name: str, repair: str) -> None:
    logger.warning("link %r: collision mesh %s is not watertight; %s", link, name, repair)


def _out_path(cache_dir: str | Path | None, name: str) -> Path:
    folder = cache.resolve_cache_dir(cache_dir) / "meshes"
    if folder in cache._unwritable:
        return cache.scratch_dir() / name
    return folder / name


def _write(mesh: trimesh.Trimesh, out: Path) -> Path:
    """Export mesh as the OBJ out (through a temporary file); a scratch copy if the cache refuses."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f"{out.stem}.{os.getpid()}.tmp.obj")
        mesh.export(str(tmp))
        os.replace(tmp, out)
    except OSError as e:
        cache.cache_unwritable(out.parent, e)
        out = cache.scratch_dir() / out.name
        mesh.export(str(out))
    return out


def _primitive_mesh(kind: str, dims: tuple[float, ...]) -> trimesh.Trimesh:
    import trimesh

    dims = tuple(float(d) for d in dims)
    if kind == "box":
        return trimesh.creation.box(extents=dims)
    if kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIVISIONS, radius=dims[0])
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=dims[0], height=dims[1], sections=_SECTIONS)
    if kind == "capsule":
        return trimesh.creation.capsule(height=dims[1], radius=dims[0], count=[_SECTIONS, _SECTIONS])
    raise MeshError(f"primitive kind {kind!r} is not one of {', '.join(PRIMITIVES)}")


def _closed_mesh(path: Path, scale: tuple[float, float, float], link: str,
                 name: str) -> tuple[trimesh.Trimesh, str | None]:
    """(the mesh of path, scaled, closed and wound outward; what was done to close it, or None)."""
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as e:  # trimesh raises many types on bad files
        raise MeshError(f"link {link!r}: mesh file {str(path)!r} is not readable "
                        f"({type(e).__name__}: {e})") from e
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshError(f"link {link!r}: mesh file {str(path)!r} holds no triangles")
    if not np.allclose(scale, 1.0):
        matrix = np.diag([*scale, 1.0])
        mesh.apply_transform(matrix)  # trimesh re-winds the faces when the determinant is negative
    repair = None
    if not mesh.is_watertight or not mesh.is_winding_consistent:
        mesh, repair = _repaired(mesh)
    if mesh.volume < 0.0:
        mesh.invert()
    if not abs(mesh.volume) > 0.0:
        raise MeshError(f"link {link!r}: mesh file {name!r} encloses no volume")
    return mesh, repair


def _repaired(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, str]:
    """(a closed version of mesh, how: holes filled, or its convex hull)."""
    import trimesh

    fixed = mesh.copy()
    fixed.merge_vertices()
    fixed.update_faces(fixed.nondegenerate_faces())
    fixed.update_faces(fixed.unique_faces())
    try:  # trimesh's repair needs networkx (the "robots" extra); without it, the hull
        trimesh.repair.fill_holes(fixed)
        trimesh.repair.fix_normals(fixed)
        repaired = fixed.is_watertight and fixed.is_winding_consistent and fixed.volume > 0.0
    except ImportError:
        repaired = False
    if repaired:
        return fixed, "its holes were filled"
    return mesh.convex_hull, "it could not be repaired: its convex hull is used"
