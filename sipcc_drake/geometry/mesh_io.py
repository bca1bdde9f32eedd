"""Loading closed triangle meshes (OBJ, STL, PLY) for signed distance fields and point clouds.

Everything downstream (the SDF sign, outward normals, the point cloud) relies on a
closed, outward-wound mesh, so this module checks that once, at load time.

Parsing a file (trimesh's OBJ reader) and checking it (watertightness and volume) cost more than
the rest of a warm grasp setup, so load_mesh keeps the parsed vertices and faces and the check's
facts in the cache directory (see cache.py), keyed by the file's bytes: editing the file makes a
new entry.

Importing trimesh (it pulls in much of scipy) costs more than a whole warm grasp setup, so
this module imports it only where a trimesh.Trimesh is really built: load_mesh,
and the parse of an uncached file. load_mesh_digest answers a warm caller's question (which
mesh is it, for the next cache key) from the cache entry alone. (Measured figures:
benchmarks/baselines/README.md.)
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import logging
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sipcc_drake.errors import MeshError
from sipcc_drake.geometry import cache

if TYPE_CHECKING:
    import trimesh

logger = logging.getLogger(__name__)

#: File suffixes load_mesh accepts (lower case).
SUPPORTED_SUFFIXES = (".obj", ".stl", ".ply")

#: Bump when what a mesh cache entry holds (or how it is parsed) changes.
#: 2: a file with non-finite vertices is refused at parse time and gets no entry.
MESH_CACHE_VERSION = 2

#: metadata key of a mesh that passed the closed-mesh checks: the mesh_digest it had then
#: (a copy keeps it; any edit of vertices or faces changes the digest, so it is checked again).
_CHECKED = "sipcc_drake_checked_digest"


def load_mesh(
    path: str | Path,
    *,
    require_watertight: bool = True,
    flip_inward: bool = True,
    cache_dir: str | Path | None = None,
) -> trimesh.Trimesh:
    """Load one triangle mesh, in the file's own frame and units (metres expected).

    Multi-part files are concatenated. Faces wound inward (negative enclosed volume) are
    flipped with a warning, or raise MeshError if not flip_inward. Raises MeshError for a
    missing file, an unsupported suffix, an unreadable or empty file, a mesh that is not
    watertight (if require_watertight), or a mesh of zero volume. The parse is cached in
    cache_dir (default: cache.default_cache_dir()) under the sha256 of the file's bytes.
    """
    import trimesh  # the caller wants a Trimesh; see the module docstring for why not above

    path = Path(path)
    content, entry = _entry_of(path, cache_dir)
    cached = _from_entry(cache.try_load_npz(entry), entry)
    if cached is not None:
        vertices, faces, digest, facts = cached
        mesh = trimesh.Trimesh(vertices, faces, process=False)
    else:
        mesh, facts = _parse_and_store(path, content, entry)
    return _checked(mesh, facts, str(path), require_watertight, flip_inward)


def load_mesh_digest(
    path: str | Path,
    *,
    require_watertight: bool = True,
    flip_inward: bool = True,
    cache_dir: str | Path | None = None,
) -> str:
    """mesh_digest(load_mesh(path, ...)) with the same checks and errors, without building a
    trimesh.Trimesh (or importing trimesh) when the file's cache entry exists.

    For callers that only key their own cache on the mesh (SDFs, point clouds, inertia) and
    load the mesh itself only when that cache misses. A mesh that must be flipped, or a file
    without a usable entry, goes through load_mesh.
    """
    path = Path(path)
    cached = _entry_as_is(path, cache_dir, require_watertight, flip_inward)
    if cached is not None:
        return cached[2]
    return mesh_digest(
        load_mesh(path, require_watertight=require_watertight, flip_inward=flip_inward, cache_dir=cache_dir)
    )


def mesh_identity(
    mesh_or_path: trimesh.Trimesh | str | os.PathLike, cache_dir: str | Path | None = None
) -> tuple[trimesh.Trimesh | None, str, str]:
    """(mesh, name, digest) of a mesh or a mesh file, for a cache keyed on the mesh's content.

    A path gives mesh None (its digest comes from the mesh cache, load_mesh_digest, so the
    caller loads the mesh only when its own cache misses) and is named by itself; an in-memory
    mesh is checked (check_mesh) and named "mesh". name: for log lines and error messages.
    """
    if isinstance(mesh_or_path, (str, os.PathLike)):
        return None, str(mesh_or_path), load_mesh_digest(mesh_or_path, cache_dir=cache_dir)
    mesh = check_mesh(mesh_or_path)
    return mesh, "mesh", mesh_digest(mesh)


def _entry_as_is(path: Path, cache_dir, require_watertight: bool, flip_inward: bool):
    """(vertices, faces, digest) of path's cache entry when it passes load_mesh's checks with no
    flip (MeshError when it fails them), else None: the caller then goes through load_mesh."""
    _, entry = _entry_of(path, cache_dir)
    cached = _from_entry(cache.try_load_npz(entry), entry)
    if cached is None or _check_facts(cached[3], str(path), require_watertight, flip_inward):
        return None
    return cached[:3]


def load_mesh_arrays(
    path: str | Path, *, cache_dir: str | Path | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float m, faces (F, 3) int) of a closed mesh file, with load_mesh's checks
    and errors; from its cache entry when there is one (no trimesh)."""
    path = Path(path)
    cached = _entry_as_is(path, cache_dir, True, True)
    if cached is not None:
        return np.asarray(cached[0], dtype=float), np.asarray(cached[1], dtype=np.int64)
    mesh = load_mesh(path, cache_dir=cache_dir)
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)


def load_mesh_volume_and_area(
    path: str | Path, *, cache_dir: str | Path | None = None
) -> tuple[float, float]:
    """(enclosed volume m^3, surface area m^2) of a closed mesh file, with load_mesh's checks and
    errors; from its cache entry's arrays when there is one (no trimesh)."""
    return mesh_volume_and_area(*load_mesh_arrays(path, cache_dir=cache_dir))


def mesh_volume_and_area(vertices: np.ndarray, faces: np.ndarray) -> tuple[float, float]:
    """(enclosed volume m^3, surface area m^2) of a closed triangle mesh: vertices (V, 3), faces (F, 3)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    cross = np.cross(b - a, c - a)
    return abs(float(np.einsum("ij,ij->", a, cross)) / 6.0), 0.5 * float(np.linalg.norm(cross, axis=1).sum())


def load_mesh_bounds(
    path: str | Path, *, cache_dir: str | Path | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners, (3,) each, of a closed mesh file's axis-aligned bounding box.

    In the file's own frame (metres), with load_mesh's checks and errors; from its cache entry
    when there is one (no trimesh).
    """
    path = Path(path)
    cached = _entry_as_is(path, cache_dir, True, True)
    vertices = cached[0] if cached is not None else load_mesh(path, cache_dir=cache_dir).vertices
    vertices = np.asarray(vertices, dtype=float)
    return vertices.min(axis=0), vertices.max(axis=0)


def check_mesh(
    mesh: trimesh.Trimesh, *, name: str = "mesh", require_watertight: bool = True
) -> trimesh.Trimesh:
    """Check (and if needed, re-orient) an in-memory mesh the way load_mesh does.

    Returns the mesh itself, or a copy with flipped faces when it was wound inward. A mesh
    load_mesh (or this) already found closed and outward-wound, unchanged since, is not
    checked again.
    """
    if len(mesh.faces) and mesh.metadata.get(_CHECKED) == mesh_digest(mesh):
        return mesh
    return _checked(mesh, _facts(mesh), name, require_watertight, True)


def mesh_digest(mesh: trimesh.Trimesh) -> str:
    """Return the sha256 hex digest of the float64 vertices and int64 faces (a cache key)."""
    return _arrays_digest(mesh.vertices, mesh.faces)


@functools.cache
def trimesh_version() -> str:
    """trimesh.__version__ (a part of cache keys: entries made by another trimesh are not
    reused), read from the package metadata as trimesh itself does, so without importing it."""
    try:
        return importlib.metadata.version("trimesh")
    except importlib.metadata.PackageNotFoundError:  # not installed as a distribution: ask it
        import trimesh

        return trimesh.__version__


def _arrays_digest(vertices: np.ndarray, faces: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def _entry_of(path: Path, cache_dir: str | Path | None) -> tuple[str, Path]:
    """(sha256 of the file's bytes, its cache entry path); MeshError for a bad path or suffix."""
    if not path.is_file():
        raise MeshError(f"mesh file {str(path)!r} does not exist (or is not a file)")
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise MeshError(
            f"mesh file {str(path)!r} has unsupported suffix {path.suffix!r}; "
            f"accepted: {', '.join(SUPPORTED_SUFFIXES)}"
        )
    try:
        content = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as e:
        raise MeshError(f"mesh file {str(path)!r} could not be read: {e}") from e
    key = cache.cache_key("mesh", content, suffix, trimesh_version(), MESH_CACHE_VERSION)
    return content, cache.resolve_cache_dir(cache_dir) / f"mesh_{key}.npz"


def _parse_and_store(path: Path, content: str, entry: Path) -> tuple[trimesh.Trimesh, dict[str, object]]:
    """Parse the file and check it; keep the arrays and facts in its cache entry."""
    mesh = _parse(path)
    facts = _facts(mesh)
    if _unchanged(path, content):  # else the file changed while parsed: keep no entry
        cache.store_npz(  # a read-only cache only costs the parse next time
            entry, vertices=np.asarray(mesh.vertices, dtype=np.float64),
            faces=np.asarray(mesh.faces, dtype=np.int64), digest=np.array(mesh_digest(mesh)),
            **{k: np.array(v) for k, v in facts.items()},
        )
    return mesh, facts


def _parse(path: Path) -> trimesh.Trimesh:
    """The file's mesh; MeshError when trimesh cannot make triangles of it or a vertex is not finite."""
    import trimesh  # only an uncached file is parsed

    what = f"mesh file {str(path)!r} is not a readable {path.suffix.lstrip('.').upper()} mesh"
    try:  # unprocessed first: processing drops non-finite vertices, leaving a hole to report
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except (UnicodeDecodeError, ImportError) as e:
        # trimesh reads text formats as UTF-8, then asks charset_normalizer (not installed) to guess
        raise MeshError(f"{what}: it is neither UTF-8 text nor a binary mesh its reader knows") from e
    except Exception as e:  # trimesh raises many types on bad files
        raise MeshError(f"{what} (the reader stopped with {type(e).__name__}: {e})") from e
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(f"{what}: it holds no triangles")
    vertices = np.asarray(loaded.vertices, dtype=float)
    bad = np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))
    if len(bad):
        raise MeshError(f"mesh file {str(path)!r} has {len(bad)} {'vertex' if len(bad) == 1 else 'vertices'} "
                        f"with a non-finite coordinate (NaN or inf), e.g. {vertices[bad[0]].tolist()}; "
                        "every coordinate must be a finite number")
    loaded.process()  # as trimesh.load(..., process=True) does: merge vertices, drop degenerate faces
    return loaded


def _unchanged(path: Path, content: str) -> bool:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest() == content
    except OSError:
        return False


def _facts(mesh: trimesh.Trimesh) -> dict[str, object]:
    """What the checks look at, computed only as far as they need (as check_mesh always did)."""
    facts: dict[str, object] = {"n_faces": int(len(mesh.faces))}
    if facts["n_faces"] == 0:
        return facts
    facts["watertight"] = bool(mesh.is_watertight)
    if not facts["watertight"]:
        return facts
    facts["winding_consistent"] = bool(mesh.is_winding_consistent)
    if not facts["winding_consistent"]:
        return facts
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh divides by the volume
        facts["volume"] = float(mesh.volume)
    facts["scale"] = float(np.max(mesh.extents)) if len(mesh.vertices) else 0.0
    return facts


def _from_entry(arrays: dict[str, np.ndarray] | None, entry: Path):
    """(vertices, faces, digest, facts) of a cache entry, or None when absent or unusable."""
    if arrays is None:
        return None
    try:
        vertices, faces = arrays["vertices"], arrays["faces"]
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"vertices {vertices.shape} and faces {faces.shape} must be (n, 3)")
        digest = _arrays_digest(vertices, faces)
        if digest != str(arrays["digest"]):
            raise ValueError("digest does not match the arrays")
        facts: dict[str, object] = {"n_faces": int(arrays["n_faces"])}
        for name, kind in (("watertight", bool), ("winding_consistent", bool), ("volume", float),
                           ("scale", float)):
            if name in arrays:
                facts[name] = kind(arrays[name])
    except (KeyError, ValueError, TypeError, IndexError) as e:
        logger.warning("mesh cache %s unusable (%s); parsing the file", entry, e)
        return None
    return vertices, faces, digest, facts


def _check_facts(facts: dict, name: str, require_watertight: bool, flip_inward: bool) -> bool:
    """The closed-mesh checks on precomputed facts (MeshError on failure); True when the
    faces are wound inward and are to be flipped."""
    if facts["n_faces"] == 0:
        raise MeshError(f"{name}: mesh has no triangles")
    if require_watertight and not facts["watertight"]:
        raise MeshError(
            f"{name}: mesh is not watertight (closed, every edge shared by exactly two faces); "
            "a signed distance needs a closed surface: close its holes (e.g. trimesh's "
            "repair.fill_holes, or MeshLab / Blender) and give the repaired file"
        )
    if not facts["watertight"]:
        return False
    if not facts["winding_consistent"]:
        raise MeshError(f"{name}: mesh faces are not consistently wound; fix the winding")
    volume, scale = facts["volume"], facts["scale"]
    if scale == 0.0 or abs(volume) <= 1e-9 * scale**3:
        raise MeshError(f"{name}: mesh encloses zero volume ({volume:g} m^3)")
    if volume < 0.0 and not flip_inward:
        raise MeshError(
            f"{name}: mesh is wound inward (volume {volume:.3g} m^3): "
            "faces must be wound counter-clockwise seen from outside"
        )
    return volume < 0.0


def _checked(
    mesh: trimesh.Trimesh, facts: dict, name: str, require_watertight: bool, flip_inward: bool
) -> trimesh.Trimesh:
    """The closed-mesh checks on precomputed facts; marks a mesh that passes them."""
    flip = _check_facts(facts, name, require_watertight, flip_inward)
    if not facts["watertight"]:
        return mesh
    if flip:
        logger.warning("%s: faces wound inward (volume %.3g m^3); flipping them", name, facts["volume"])
        mesh = mesh.copy()
        mesh.invert()
    mesh.metadata[_CHECKED] = mesh_digest(mesh)
    return mesh
