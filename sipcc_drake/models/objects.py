"""Object models: a closed mesh in the object frame O with its mass, centre of mass and friction.

An object is a built-in name, a JSON sidecar, an SDFormat or URDF description, or a bare mesh
(OBJ, STL, PLY; STL and PLY are converted to OBJ in the cache, since Drake takes no STL for
hulls). Its uniform-density inertia about the centre of mass is cached beside the meshes.
Units are SI (metres, kilograms).
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.multibody.tree import RotationalInertia, SpatialInertia

from sipcc_drake.errors import InputError, MeshError, ModelError
from sipcc_drake.geometry import cache
from sipcc_drake.geometry.mesh_io import load_mesh, load_mesh_bounds, load_mesh_digest, trimesh_version
from sipcc_drake.json_file import json_type, read_json_file
from sipcc_drake.models.registry import (
    MESH_SUFFIXES,
    OBJECT_DESCRIPTION_SUFFIXES,
    OBJECTS,
    local_tag,
    locate_model,
    parse_xml,
    require_file,
)

logger = logging.getLogger(__name__)

DEFAULT_FRICTION = 0.7  # the paper's Coulomb coefficient


@dataclass(frozen=True)
class ObjectModel:
    """An object to grasp: a closed mesh in its frame O plus its physical data.

    mesh_path: watertight, outward-wound OBJ in frame O (metres). description_path: the SDFormat
    or URDF file it came from, or None for a bare mesh. mass: kg (> 0). com_O: (3,) centre of
    mass in O, metres. friction: Coulomb coefficient (>= 0).
    """

    name: str
    mesh_path: Path
    description_path: Path | None
    mass: float
    com_O: np.ndarray = field(compare=False)
    friction: float = DEFAULT_FRICTION

    def __post_init__(self) -> None:
        com = np.array(self.com_O, dtype=float)
        com.flags.writeable = False
        object.__setattr__(self, "com_O", com)


def _closed_mesh(path: Path, cache_dir: str | Path | None = None) -> None:
    """Insist the mesh file is closed and outward-wound (positive volume); MeshError if not.

    Through mesh_io, so the parse is cached and the checks' facts with it (a warm check
    builds no mesh).
    """
    require_file(path, "mesh", MeshError)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"mesh {str(path)!r} has unsupported suffix {path.suffix!r}; "
                        f"accepted: {', '.join(MESH_SUFFIXES)}")
    load_mesh_digest(path, require_watertight=True, flip_inward=False, cache_dir=cache_dir)


def _as_obj(path: Path) -> Path:
    """The mesh itself if OBJ; else an OBJ copy in the cache (Drake takes no STL for hulls)."""
    if path.suffix.lower() == ".obj":
        return path.resolve()
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    out = cache.default_cache_dir() / "meshes" / f"{path.stem}-{digest}.obj"
    try:
        _convert_to_obj(path, out)
    except OSError as e:  # an unwritable cache: a copy of this process's own, removed at exit
        cache.cache_unwritable(out.parent, e)
        out = cache.scratch_dir() / out.name
        _convert_to_obj(path, out)
    return out


def _convert_to_obj(path: Path, out: Path) -> None:
    """Export the mesh at path as the OBJ out, unless out is there already."""
    if out.is_file():
        return
    import trimesh  # only a conversion needs it (slow to import)

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp.obj")
    trimesh.load(str(path), force="mesh").export(str(tmp))
    os.replace(tmp, out)
    logger.info("converted %s to %s", path, out)


def _bad_value(problem: str, key: str, source: str | None) -> InputError:
    """InputError for a bad ``key`` (mass, com, friction) of an object.

    Given as an argument (source None) it carries the field, for an app to name its flag; read
    from a file it names the file.
    """
    if source is None:
        return InputError(problem, field=key)
    return InputError(f"{source}: {key} {problem}")


def _check_mass(mass: object, source: str | None) -> float:
    """Mass as a float; InputError unless a finite number > 0 (kg). source: the file it came from."""
    problem = f"must be a finite number > 0 (kg), got {mass!r}"
    if isinstance(mass, bool):  # a string is fine: an XML description's mass is text
        raise _bad_value(problem, "mass", source)
    try:
        value = float(mass)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError) as e:
        raise _bad_value(problem, "mass", source) from e
    if not math.isfinite(value) or value <= 0:
        raise _bad_value(problem, "mass", source)
    return value


def _check_friction(friction: object, source: str | None) -> float:
    """Friction as a float; InputError unless a finite number >= 0. source: as for _check_mass."""
    problem = f"must be a finite number >= 0 (Coulomb coefficient), got {friction!r}"
    if isinstance(friction, bool):
        raise _bad_value(problem, "friction", source)
    try:
        value = float(friction)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError) as e:
        raise _bad_value(problem, "friction", source) from e
    if not math.isfinite(value) or value < 0:
        raise _bad_value(problem, "friction", source)
    return value


def _check_com(com: object, source: str | None) -> np.ndarray:
    """Centre of mass as a (3,) array; InputError unless 3 finite numbers (m). source: as for _check_mass."""
    problem = f"must be 3 finite numbers (metres, object frame), got {com!r}"
    try:
        value = np.asarray(com, dtype=float)
    except (TypeError, ValueError) as e:
        raise _bad_value(problem, "com", source) from e
    if value.shape != (3,) or not np.all(np.isfinite(value)):
        raise _bad_value(problem, "com", source)
    return value


#: How far (a fraction of the largest extent) a centre of mass may lie outside its object's
#: bounding box: rounding in a description, not a mass outside the object.
COM_BOX_MARGIN = 0.01


def _check_com_in_box(com: np.ndarray, mesh_path: Path, source: str | None,
                      cache_dir: str | Path | None) -> None:
    """Raise InputError unless com lies in the mesh's axis-aligned bounding box (frame O).

    Give or take COM_BOX_MARGIN: the centre of mass of a solid lies within its convex hull.
    """
    lower, upper = load_mesh_bounds(mesh_path, cache_dir=cache_dir)
    margin = COM_BOX_MARGIN * float(np.max(upper - lower))
    if np.all(com >= lower - margin) and np.all(com <= upper + margin):
        return
    box = ", ".join(f"{axis} [{lo:.4g}, {hi:.4g}]" for axis, lo, hi in zip("xyz", lower, upper))
    raise _bad_value(f"({', '.join(f'{c:.4g}' for c in com)}) m lies outside the object: the centre of mass "
                     f"must lie within the bounding box of {str(mesh_path)!r}, {box} m (object frame)",
                     "com", source)


def _mesh_uri(uri: str, base: Path) -> Path:
    if uri.startswith("file://"):
        uri = uri[len("file://"):]
    if "://" in uri:
        raise ModelError(f"description in {str(base)!r}: mesh URI {uri!r} is not supported; "
                         "use a path relative to the description or an absolute path")
    p = Path(uri)
    return p if p.is_absolute() else base / p


def _read_xml_object(path: Path) -> dict:
    """Mesh, mass, com and friction of the first link of an SDFormat/URDF object description."""
    root = parse_xml(path)
    link = next((e for e in root.iter() if local_tag(e.tag) == "link"), None)
    if link is None:
        raise ModelError(f"object description {str(path)!r} has no <link>")
    out: dict = {}
    inertial = next((e for e in link if local_tag(e.tag) == "inertial"), None)
    if inertial is not None:
        for e in inertial:
            tag = local_tag(e.tag)
            if tag == "mass":
                out["mass"] = e.get("value", e.text)
            elif tag == "pose" and e.text:
                out["com"] = _xml_numbers(e.text.split()[:3], path, "<inertial><pose>")
            elif tag == "origin":
                out["com"] = _xml_numbers(e.get("xyz", "0 0 0").split(), path, "<inertial><origin xyz=>")
    meshes = []
    for kind in ("collision", "visual"):
        for geom in (e for e in link if local_tag(e.tag) == kind):
            for mesh in (e for e in geom.iter() if local_tag(e.tag) == "mesh"):
                uri = mesh.get("filename") or next((c.text for c in mesh if local_tag(c.tag) == "uri"), None)
                if uri:
                    meshes.append(uri.strip())
    if not meshes:
        raise ModelError(f"object description {str(path)!r} has no mesh geometry in its first link")
    out["mesh"] = _mesh_uri(meshes[0], path.parent)
    mu = next((e.text for e in link.iter() if local_tag(e.tag) == "mu" and e.text), None)
    if mu is not None:
        out["friction"] = mu
    return out


def _xml_numbers(texts: list[str], path: Path, where: str) -> list[float]:
    try:
        return [float(v) for v in texts]
    except ValueError as e:
        raise ModelError(f"object description {str(path)!r}: {where} must hold numbers, "
                         f"got {' '.join(texts)!r}") from e


def resolve_object(name_or_path: str | os.PathLike, mass: float | None = None,
                   com: np.ndarray | None = None, friction: float | None = None, *,
                   cache_dir: str | Path | None = None) -> ObjectModel:
    """A built-in object by name (see OBJECTS) or a file: .sdf/.urdf/.json description or bare mesh.

    A description supplies mesh, mass and centre of mass; a bare mesh (OBJ, STL, PLY) needs
    mass, and com defaults to its volume centroid. Arguments given here override the file.
    friction defaults to 0.7. STL/PLY meshes are converted to OBJ in the cache directory; the
    mesh's parse is cached in cache_dir (default cache.default_cache_dir()).
    Raises ModelError / MeshError (unknown name, missing file, unsupported suffix, mesh not
    watertight) and InputError (mass <= 0, friction < 0, com not 3 finite numbers or outside the
    mesh's bounding box, give or take COM_BOX_MARGIN). An InputError about an argument given here
    carries its name as ``field`` ("mass", "com", "friction"); one about a value read from the
    file names the file instead.
    """
    text = str(name_or_path)
    accepted = OBJECT_DESCRIPTION_SUFFIXES + MESH_SUFFIXES
    path, name = locate_model("object", "object file", text, OBJECTS, accepted)
    suffix = path.suffix.lower()
    description: Path | None = None
    data: dict = {}
    if suffix in MESH_SUFFIXES:
        mesh_file = path
    else:
        description = require_file(path, "object description").resolve()
        if suffix == ".json":
            data = read_json_file(path, "object sidecar", ModelError)
            if not isinstance(data, dict):
                raise ModelError(f"object sidecar {str(path)!r}: expected a JSON object "
                                 f"{{\"mesh\": ..., \"mass\": ..., ...}}, got {json_type(data)}")
            if not isinstance(data.get("mesh"), str):
                raise ModelError(f"object sidecar {str(path)!r} has no 'mesh' entry (a mesh file path)")
            data["mesh"] = _mesh_uri(str(data["mesh"]), path.parent)
            if data.get("description"):
                description = _mesh_uri(str(data["description"]), path.parent).resolve()
                require_file(description, "object description")
        else:
            data = _read_xml_object(path)
        mesh_file = data["mesh"]
    _closed_mesh(Path(mesh_file), cache_dir)
    source = str(path)
    if mass is None and "mass" not in data:
        raise InputError(f"is required (kg, > 0): {source!r} has no mass of its own", field="mass")
    mass_value = _check_mass(mass, None) if mass is not None else _check_mass(data["mass"], source)
    if com is not None or "com" in data:
        com_source = None if com is not None else source
        com_value = _check_com(com if com is not None else data["com"], com_source)
        _check_com_in_box(com_value, Path(mesh_file), com_source, cache_dir)
    else:  # the volume centroid: only here is the mesh itself needed
        mesh = load_mesh(Path(mesh_file), require_watertight=True, flip_inward=False, cache_dir=cache_dir)
        com_value = np.array(mesh.center_mass, dtype=float)
    if friction is not None:
        friction_value = _check_friction(friction, None)
    else:
        friction_value = _check_friction(data.get("friction", DEFAULT_FRICTION), source)
    return ObjectModel(name=name, mesh_path=_as_obj(Path(mesh_file)), description_path=description,
                       mass=mass_value, com_O=com_value, friction=friction_value)


#: Bump when central_inertia's arithmetic changes: cached inertias are then recomputed.
INERTIA_CACHE_VERSION = 1


def spatial_inertia(obj: ObjectModel, cache_dir: str | Path | None = None) -> SpatialInertia:
    """Uniform-density inertia of the object's mesh scaled to its mass, about obj.com_O."""
    I_com = central_inertia(obj, cache_dir)
    inertia = RotationalInertia(I_com[0, 0], I_com[1, 1], I_com[2, 2], I_com[0, 1], I_com[0, 2], I_com[1, 2])
    return SpatialInertia.MakeFromCentralInertia(obj.mass, obj.com_O, inertia)


def central_inertia(obj: ObjectModel, cache_dir: str | Path | None) -> np.ndarray:
    """(3, 3) kg m^2 about obj.com_O, cached as npz keyed by (mesh digest, mass, com, versions).

    trimesh's mass properties are computed twice (volume, then at the scaled density) and cost
    a large share of building the scene; the mesh is loaded only on a miss.
    """
    digest = load_mesh_digest(obj.mesh_path, require_watertight=False, cache_dir=cache_dir)
    key = cache.cache_key("inertia", digest, float(obj.mass), tuple(float(c) for c in obj.com_O),
                          trimesh_version(), INERTIA_CACHE_VERSION)
    path = cache.resolve_cache_dir(cache_dir) / f"inertia_{key}.npz"
    arrays = cache.try_load_npz(path)
    if arrays is not None and arrays.get("I_com", np.empty(0)).shape == (3, 3):
        return np.array(arrays["I_com"], dtype=float)
    m = load_mesh(obj.mesh_path, require_watertight=False, cache_dir=cache_dir).copy()
    m.density = obj.mass / m.volume
    I_centroid = np.array(m.moment_inertia)
    d = obj.com_O - np.array(m.center_mass)
    I_com = I_centroid + obj.mass * (d @ d * np.eye(3) - np.outer(d, d))  # parallel axis, still valid
    I_com = 0.5 * (I_com + I_com.T)
    cache.store_npz(path, I_com=I_com)  # a read-only cache only costs the computation next time
    return I_com
