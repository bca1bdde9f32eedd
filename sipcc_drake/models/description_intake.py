"""A robot description made parseable by Drake as it comes: a rewritten copy in the cache when needed.

Descriptions as robot packages ship them name their meshes by package:// URIs, in STL, PLY or
COLLADA, and carry mimic tags Drake refuses (a mimic of a joint that does not exist, mimics on
fixed joints). prepare_description reads the file (never writing it) and, when any of that is
so, writes a copy into the cache (robots/<stem>-<key>.urdf or .sdf) in which

- every mesh URI is an absolute path (models.packages resolves package://, package:///,
  model:// and file://; an unresolvable package is an UnresolvedPackageError);
- STL, PLY and DAE meshes, visual and collision, are OBJ copies (meshes/<stem>-<sha>.obj;
  DAE needs the pip package pycollada); a collision mesh that is scaled or not closed is the
  closed OBJ in metres geometry.contact_meshes makes of it (scale baked in, holes filled or its
  convex hull, with a warning naming the link), so Drake's own queries (the success test's
  exact distances, self-collision) see the geometry the SDFs are built from;
- a mesh of another format, or one that cannot be read, is dropped with a warning naming
  the link, as is a mimic tag naming a missing joint, or on or of a fixed joint.

A description that needs none of that is handed to Drake as it is (the built-in robots).
"""

from __future__ import annotations

import hashlib
import logging
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from sipcc_drake.atomic import write_bytes_atomic
from sipcc_drake.errors import MeshError, ModelError
from sipcc_drake.geometry import cache
from sipcc_drake.geometry.contact_meshes import contact_mesh_file
from sipcc_drake.geometry.mesh_io import trimesh_version
from sipcc_drake.models.packages import PackageResolver
from sipcc_drake.models.registry import local_tag, parse_xml

logger = logging.getLogger(__name__)

#: Bump when the copy prepare_description writes for the same input changes.
INTAKE_VERSION = 1

#: Mesh suffixes Drake's parser and viewers take as they are.
DRAKE_MESH_SUFFIXES = (".obj", ".gltf", ".vtk")
#: Mesh suffixes converted to OBJ.
CONVERTED_SUFFIXES = (".stl", ".ply", ".dae")


@dataclass(frozen=True)
class PreparedDescription:
    """The file to hand Drake's parser and what was changed to make it.

    parse_path: the description itself, or its rewritten copy in the cache. changes: one line
    per change ("3 mesh URIs resolved", "link 'x': visual mesh y.stl converted to OBJ").
    dropped: one line per element left out (each was also logged as a warning).
    """

    source_path: Path
    parse_path: Path
    changes: tuple[str, ...] = ()
    dropped: tuple[str, ...] = ()

    @property
    def rewritten(self) -> bool:
        """The parse path is a copy in the cache, not the description itself."""
        return self.parse_path != self.source_path


def _register_namespaces(path: Path) -> None:
    """Keep the file's namespace prefixes (drake:) when ElementTree writes the copy."""
    try:
        for _, (prefix, uri) in ET.iterparse(path, events=("start-ns",)):
            if prefix:
                ET.register_namespace(prefix, uri)
    except ET.ParseError:
        pass  # parse_xml reports it


def _parent_map(root: ET.Element) -> dict[ET.Element, ET.Element]:
    return {child: parent for parent in root.iter() for child in parent}


def _owner(element: ET.Element, parents: dict[ET.Element, ET.Element]) -> tuple[str, str, ET.Element | None]:
    """(link name, 'visual'/'collision'/'', the visual or collision element) above a mesh element."""
    kind, holder, node = "", None, element
    while node in parents:
        node = parents[node]
        tag = local_tag(node.tag)
        if tag in ("visual", "collision") and holder is None:
            kind, holder = tag, node
        if tag == "link":
            return node.get("name", "?"), kind, holder
    return "?", kind, holder


def prepare_description(
    path: str | os.PathLike,
    *,
    package_paths: Iterable[tuple[str, Path]] = (),
    cache_dir: str | Path | None = None,
) -> PreparedDescription:
    """The description at path as Drake can parse it (module docstring); never modifies it.

    package_paths: (NAME, folder) pairs searched first for package:// URIs.
    """
    path = Path(path).resolve()
    _register_namespaces(path)
    root = parse_xml(path)
    resolver = PackageResolver(path, package_paths)
    parents = _parent_map(root)
    changes: list[str] = []
    dropped: list[str] = []
    n_resolved = 0
    for element in list(root.iter()):
        if local_tag(element.tag) != "mesh":
            continue
        uri_child = next((c for c in element if local_tag(c.tag) == "uri"), None)  # SDFormat
        uri = element.get("filename") if uri_child is None else (uri_child.text or "")
        if uri is None:
            continue
        link, kind, holder = _owner(element, parents)
        what = f"{kind or 'mesh'} mesh of link {link!r}"
        mesh_file = resolver.resolve(uri, what=what)
        new = mesh_file
        suffix = mesh_file.suffix.lower()
        reason = None
        if suffix in CONVERTED_SUFFIXES:
            try:
                new = _as_obj(mesh_file, cache_dir)
                changes.append(f"link {link!r}: {kind} mesh {mesh_file.name} converted to OBJ")
            except MeshError as e:
                reason = str(e)
        elif suffix not in DRAKE_MESH_SUFFIXES:
            accepted = ", ".join(DRAKE_MESH_SUFFIXES + CONVERTED_SUFFIXES)
            reason = f"mesh format {mesh_file.suffix!r} is not one of {accepted}"
        if reason is not None:
            if holder is not None and holder in parents:
                parents[holder].remove(holder)
                line = f"link {link!r}: {kind} geometry {mesh_file.name} not used: {reason}"
                logger.warning("%s: %s", path, line)
                dropped.append(line)
                continue
            raise ModelError(f"robot description {str(path)!r}: {what}: {reason}")
        if kind == "collision" and uri_child is None:  # URDF: Drake collides the closed contact mesh
            scale = _scale_of(element, path, link)
            closed = contact_mesh_file(link=link, mesh_path=new, scale=scale, cache_dir=cache_dir,
                                       source_name=str(mesh_file))
            if closed != new or scale != (1.0, 1.0, 1.0):
                changes.append(f"link {link!r}: collision mesh {mesh_file.name} made a closed OBJ in metres")
                new = closed
                element.attrib.pop("scale", None)
        text = str(new)
        if "://" in uri:  # a plain path is rewritten too, but needs no copy of its own
            n_resolved += 1
        if uri_child is None:
            element.set("filename", text)
        else:
            uri_child.text = text
    dropped += _drop_bad_mimics(root, parents, path)
    changes += _rename_conflicting_materials(root)
    if n_resolved == 0 and not dropped and not changes:
        return PreparedDescription(path, path)
    if n_resolved:
        changes.insert(0, f"{n_resolved} mesh URIs resolved to absolute paths")
    data = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    key = cache.cache_key("description", hashlib.sha256(data).hexdigest(), INTAKE_VERSION)
    out = cache.resolve_cache_dir(cache_dir) / "robots" / f"{path.stem}-{key}{path.suffix}"
    if not out.is_file():
        try:
            write_bytes_atomic(out, data)
        except OSError as e:
            cache.cache_unwritable(out.parent, e)
            out = cache.scratch_dir() / out.name
            write_bytes_atomic(out, data)
    logger.info("robot description %s handed to Drake as %s (%s)", path, out, "; ".join(changes + dropped))
    return PreparedDescription(path, out, tuple(changes), tuple(dropped))


def _scale_of(element: ET.Element, path: Path, link: str) -> tuple[float, float, float]:
    """The (3,) scale of a URDF <mesh> (1 when absent); ModelError naming the link when malformed."""
    text = element.get("scale")
    if text is None:
        return (1.0, 1.0, 1.0)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) == 1:
        values *= 3
    if len(values) != 3 or not all(v == v and abs(v) not in (0.0, float("inf")) for v in values):
        raise ModelError(f"robot description {str(path)!r}: collision mesh of link {link!r} has scale "
                         f"{text!r}; expected 3 (or 1) finite non-zero numbers")
    return (values[0], values[1], values[2])


def _material_value(material: ET.Element) -> tuple:
    color = next((c.get("rgba", "") for c in material if local_tag(c.tag) == "color"), "")
    texture = next((c.get("filename", "") for c in material if local_tag(c.tag) == "texture"), "")
    return tuple(float(v) for v in color.split()) if color.strip() else (), texture


def _rename_conflicting_materials(root: ET.Element) -> list[str]:
    """Rename a visual's inline material that redefines a named material with other values.

    Drake refuses a URDF that defines one material name twice differently (xacro output
    often does); the robot-level definitions are kept, the inline ones renamed NAME_2, ...
    """
    if local_tag(root.tag) != "robot":
        return []
    top = [m for m in root if local_tag(m.tag) == "material"]
    inline = [m for m in root.iter() if local_tag(m.tag) == "material" and m not in top]
    defined: dict[str, tuple] = {}
    changes = []
    for material in top + inline:
        name = material.get("name")
        if not name or len(material) == 0:
            continue
        value = _material_value(material)
        if name not in defined:
            defined[name] = value
            continue
        if defined[name] == value:
            continue
        k = 2
        while f"{name}_{k}" in defined and defined[f"{name}_{k}"] != value:
            k += 1
        material.set("name", f"{name}_{k}")
        defined[f"{name}_{k}"] = value
        changes.append(f"material {name!r} redefined with other values: renamed {name}_{k}")
    return changes


def _drop_bad_mimics(root: ET.Element, parents: dict[ET.Element, ET.Element], path: Path) -> list[str]:
    """Remove mimic tags that name a missing joint or sit on, or name, a fixed joint (warning each)."""
    joints = {j.get("name"): j.get("type", "") for j in root.iter() if local_tag(j.tag) == "joint"
              and j.get("name") is not None and j.get("type") is not None}
    dropped = []
    for joint in root.iter():
        if local_tag(joint.tag) != "joint" or joint.get("type") is None:
            continue
        for mimic in [c for c in joint if local_tag(c.tag) == "mimic"]:
            target = mimic.get("joint")
            if target not in joints:
                why = f"names joint {target!r}, which does not exist"
            elif joints[joint.get("name")] == "fixed":
                why = "is on a fixed joint"
            elif joints[target] == "fixed":
                why = f"names the fixed joint {target!r}"
            else:
                continue
            joint.remove(mimic)
            line = f"joint {joint.get('name')!r}: mimic tag not used: it {why}"
            logger.warning("%s: %s", path, line)
            dropped.append(line)
    return dropped


def _as_obj(mesh_file: Path, cache_dir: str | Path | None) -> Path:
    """An OBJ copy of an STL, PLY or DAE file in the cache (made once, keyed by its bytes)."""
    digest = hashlib.sha256(mesh_file.read_bytes()).hexdigest()
    key = cache.cache_key("obj", digest, trimesh_version(), INTAKE_VERSION)[:20]
    out = cache.resolve_cache_dir(cache_dir) / "meshes" / f"{mesh_file.stem}-{key}.obj"
    if out.is_file():
        return out
    import trimesh  # only a conversion needs it

    try:
        mesh = trimesh.load(str(mesh_file), force="mesh")
    except ImportError as e:
        raise MeshError(f"reading {mesh_file.suffix} needs a package trimesh did not find ({e}); "
                        "for COLLADA (.dae): pip install pycollada") from e
    except Exception as e:  # trimesh raises many types on bad files
        raise MeshError(f"{str(mesh_file)!r} is not readable ({type(e).__name__}: {e})") from e
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshError(f"{str(mesh_file)!r} holds no triangles")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f"{out.stem}.{os.getpid()}.tmp.obj")
        mesh.export(str(tmp), include_normals=False)
        os.replace(tmp, out)
    except OSError as e:
        cache.cache_unwritable(out.parent, e)
        out = cache.scratch_dir() / out.name
        mesh.export(str(out), include_normals=False)
    return out
