"""Robot and object models: a name registry, file checks, and the Drake scene they go into.

Built-in models live in the repository's models/ directory (found relative to this file, so
it works for an editable install); set $SIPCC_DRAKE_MODELS to use another directory.

Frames: the robot's base body B (the gripper's palm) gets a free-floating
RpyFloatingJoint to world, q = [roll, pitch, yaw, x, y, z] first, then the robot's own joints
in Drake's order. An object O is welded to world at X_WO. Units are SI (metres, kilograms).
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from pydrake.geometry import Convex, Mesh, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    ModelInstanceIndex,
    RigidBody,
    RotationalInertia,
    RpyFloatingJoint,
    SpatialInertia,
)
from pydrake.systems.framework import Diagram, DiagramBuilder

from sipcc_drake.errors import InputError, MeshError, ModelError
from sipcc_drake.geometry import cache
from sipcc_drake.geometry.mesh_io import load_mesh, load_mesh_bounds, load_mesh_digest, trimesh_version
from sipcc_drake.json_file import json_type, read_json_file

logger = logging.getLogger(__name__)

#: Built-in robots: name -> description path relative to the models directory.
ROBOTS: dict[str, str] = {
    "gripper": "gripper/gripper.urdf",
    "humanoid": "humanoid/humanoid.urdf",
}

#: Built-in objects: name -> JSON sidecar {mass, com, friction, mesh, description} (relative).
OBJECTS: dict[str, str] = {
    "sphere": "objects/sphere.json",
    "wineglass": "objects/wineglass.json",
    "bowl": "objects/bowl.json",
    "big_sphere": "objects/big_sphere.json",
}

ROBOT_SUFFIXES = (".urdf", ".sdf")
OBJECT_DESCRIPTION_SUFFIXES = (".sdf", ".urdf", ".json")
MESH_SUFFIXES = (".obj", ".stl", ".ply")

DEFAULT_FRICTION = 0.7  # the paper's Coulomb coefficient
GRAVITY_W = (0.0, 0.0, -9.8)  # m/s^2, as in the paper

#: Bounds the scene puts on the floating base's roll/yaw (rad): wide enough to wrap once
#: either way without a hard stop at +/-pi.
BASE_ANGLE_LIMIT = 2.0 * math.pi
#: Pitch is kept within +/-(pi/2 - this) rad, off the RPY singularity at +/-90 degrees.
BASE_PITCH_MARGIN = 0.05
FLOATING_JOINT_NAME = "base"
FLOATING_Q_NAMES = ("base_roll", "base_pitch", "base_yaw", "base_x", "base_y", "base_z")


class Coupling(NamedTuple):
    """A joint coupling q[joint] = multiplier * q[mimicked_joint] + offset (rad or m)."""

    joint: str
    mimicked_joint: str
    multiplier: float
    offset: float


@dataclass(frozen=True)
class RobotModel:
    """A robot description file and how it is mounted.

    name: registry name or the file's stem. description_path: URDF or SDFormat file.
    floating_base: the scene adds an RpyFloatingJoint between world and the base body.
    couplings: the description's mimic couplings, for the solver's linear equality constraints.
    """

    name: str
    description_path: Path
    floating_base: bool = True
    couplings: tuple[Coupling, ...] = ()
    #: (roll, pitch, yaw) rad of the frame F on the base body that the floating joint moves
    #: (R_BF); chosen so that the robot's usual working orientation is near rpy = 0, far from
    #: the RPY singularity at pitch = +/-90 deg. Read from "floating_base_rpy" of the optional
    #: sidecar <description stem>.grasp.json.
    base_frame_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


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


def models_dir() -> Path:
    """The directory of built-in models: $SIPCC_DRAKE_MODELS, else the repository's models/."""
    env = os.environ.get("SIPCC_DRAKE_MODELS")
    return Path(env) if env else Path(__file__).resolve().parents[1] / "models"


def _cache_dir() -> Path:
    env = os.environ.get("SIPCC_DRAKE_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "sipcc_drake"


def _require_file(path: Path, what: str, error: type[ModelError] = ModelError) -> Path:
    if not path.is_file():
        raise error(f"{what} file {str(path)!r} does not exist (or is not a file)")
    return path


def _parse_xml(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ModelError(f"description {str(path)!r} is not well-formed XML: {e}") from e


def _local(tag: str) -> str:
    """Tag name without an XML namespace ('{http://drake.mit.edu}mimic' -> 'mimic')."""
    return tag.rsplit("}", 1)[-1]


def _couplings_of(path: Path) -> tuple[Coupling, ...]:
    """Mimic couplings of a URDF (<mimic>) or SDFormat (<drake:mimic>) description."""
    out = []
    for joint in _parse_xml(path).iter():
        if _local(joint.tag) != "joint":
            continue
        for child in joint:
            if _local(child.tag) != "mimic":
                continue
            try:
                out.append(Coupling(joint.get("name", ""), child.attrib["joint"],
                                    float(child.get("multiplier", 1.0)), float(child.get("offset", 0.0))))
            except (KeyError, ValueError) as e:
                raise ModelError(f"description {str(path)!r}: joint {joint.get('name')!r} has a bad "
                                 f"mimic element {child.attrib}: needs joint=, numeric multiplier=/offset=") from e
    return tuple(out)


def _unknown_name(kind: str, name: str, registry: dict[str, str], suffixes: tuple[str, ...]) -> ModelError:
    return ModelError(f"unknown {kind} model name {name!r}: valid names are {', '.join(sorted(registry))}, "
                      f"or a path to a file ending in {', '.join(suffixes)}")


def _name_or_path(kind: str, what: str, text: str, registry: dict[str, str],
                  suffixes: tuple[str, ...]) -> tuple[Path, str]:
    """(path, name) of a built-in name or a file path with an accepted suffix; ModelError otherwise."""
    if text in registry:
        return models_dir() / registry[text], text
    path = Path(text)
    if path.suffix == "":
        raise _unknown_name(kind, text, registry, suffixes)
    if path.suffix.lower() not in suffixes:
        raise ModelError(f"{what} {text!r} has unsupported suffix {path.suffix!r}; "
                         f"accepted: {', '.join(suffixes)}")
    return path, path.stem


def resolve_robot(name_or_path: str | os.PathLike, *, floating_base: bool = True) -> RobotModel:
    """A built-in robot by name (see ROBOTS) or a .urdf/.sdf file by path.

    Raises ModelError for an unknown name, an unsupported suffix or a missing file.
    """
    path, name = _name_or_path("robot", "robot description", str(name_or_path), ROBOTS, ROBOT_SUFFIXES)
    _require_file(path, "robot description")
    return RobotModel(name=name, description_path=path.resolve(), floating_base=floating_base,
                      couplings=_couplings_of(path), base_frame_rpy=_base_frame_rpy(path))


def _base_frame_rpy(path: Path) -> tuple[float, float, float]:
    sidecar = path.with_name(path.stem + ".grasp.json")
    if not sidecar.is_file():
        return (0.0, 0.0, 0.0)
    data = read_json_file(sidecar, "grasp sidecar", ModelError)
    if not isinstance(data, dict):
        raise ModelError(f"grasp sidecar {str(sidecar)!r}: expected a JSON object, got {json_type(data)}")
    try:
        values = data.get("floating_base_rpy", [0.0, 0.0, 0.0])
        rpy = tuple(float(v) for v in values)
    except (ValueError, TypeError, AttributeError) as e:
        raise ModelError(f"{sidecar}: floating_base_rpy must be 3 numbers (rad): {e}") from e
    if len(rpy) != 3 or not all(math.isfinite(v) for v in rpy):
        raise ModelError(f"{sidecar}: floating_base_rpy must be 3 finite numbers (rad), got {values!r}")
    return rpy


# --------------------------------------------------------------------------------------------
# Objects


def _closed_mesh(path: Path, cache_dir: str | Path | None = None) -> None:
    """Insist the mesh file is closed and outward-wound (positive volume); MeshError if not.

    Through mesh_io, so the parse is cached and the checks' facts with it (a warm check
    builds no mesh).
    """
    _require_file(path, "mesh", MeshError)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"mesh {str(path)!r} has unsupported suffix {path.suffix!r}; "
                        f"accepted: {', '.join(MESH_SUFFIXES)}")
    load_mesh_digest(path, require_watertight=True, flip_inward=False, cache_dir=cache_dir)


def _as_obj(path: Path) -> Path:
    """The mesh itself if OBJ; else an OBJ copy in the cache (Drake takes no STL for hulls)."""
    if path.suffix.lower() == ".obj":
        return path.resolve()
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    out = _cache_dir() / "meshes" / f"{path.stem}-{digest}.obj"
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
    import trimesh  # only a conversion needs it (~0.5 s to import)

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
    root = _parse_xml(path)
    link = next((e for e in root.iter() if _local(e.tag) == "link"), None)
    if link is None:
        raise ModelError(f"object description {str(path)!r} has no <link>")
    out: dict = {}
    inertial = next((e for e in link if _local(e.tag) == "inertial"), None)
    if inertial is not None:
        for e in inertial:
            tag = _local(e.tag)
            if tag == "mass":
                out["mass"] = e.get("value", e.text)
            elif tag == "pose" and e.text:
                out["com"] = _xml_numbers(e.text.split()[:3], path, "<inertial><pose>")
            elif tag == "origin":
                out["com"] = _xml_numbers(e.get("xyz", "0 0 0").split(), path, "<inertial><origin xyz=>")
    meshes = []
    for kind in ("collision", "visual"):
        for geom in (e for e in link if _local(e.tag) == kind):
            for mesh in (e for e in geom.iter() if _local(e.tag) == "mesh"):
                uri = mesh.get("filename") or next((c.text for c in mesh if _local(c.tag) == "uri"), None)
                if uri:
                    meshes.append(uri.strip())
    if not meshes:
        raise ModelError(f"object description {str(path)!r} has no mesh geometry in its first link")
    out["mesh"] = _mesh_uri(meshes[0], path.parent)
    mu = next((e.text for e in link.iter() if _local(e.tag) == "mu" and e.text), None)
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
    path, name = _name_or_path("object", "object file", text, OBJECTS, accepted)
    suffix = path.suffix.lower()
    description: Path | None = None
    data: dict = {}
    if suffix in MESH_SUFFIXES:
        mesh_file = path
    else:
        description = _require_file(path, "object description").resolve()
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
                _require_file(description, "object description")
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


# --------------------------------------------------------------------------------------------
# Scene


class ContactLink(NamedTuple):
    """A robot collision mesh that can touch the object: its body, file and pose X_BG in B."""

    body: RigidBody
    mesh_path: Path
    X_BG: RigidTransform


@dataclass
class Scene:
    """A built Drake diagram holding the robot and the object welded to world at X_WO.

    The plant's position vector q is the robot's (the welded object adds none): with a floating
    base it starts [roll, pitch, yaw, x, y, z] (rad, m) of the base body in world.
    """

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    robot_instance: ModelInstanceIndex
    object_instance: ModelInstanceIndex
    robot: RobotModel
    object: ObjectModel
    X_WO: RigidTransform
    contact_links: list[ContactLink]
    base_body: RigidBody
    object_body: RigidBody

    def q_names(self) -> list[str]:
        """Names of the entries of q in order: base_roll..base_z (if floating), then joint names."""
        names = [""] * self.plant.num_positions()
        for index in self.plant.GetJointIndices():
            joint = self.plant.get_joint(index)
            start, n = joint.position_start(), joint.num_positions()
            if n == 0:
                continue
            if joint.name() == FLOATING_JOINT_NAME and isinstance(joint, RpyFloatingJoint):
                labels = list(FLOATING_Q_NAMES)
            elif n == 1:
                labels = [joint.name()]
            else:
                labels = [f"{joint.name()}_{joint.position_suffix(i)}" for i in range(n)]
            names[start:start + n] = labels
        return names

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds on q, (nq,) each, rad or m.

        Robot joints: the description's limits. Floating base: x, y, z unbounded; roll and yaw
        within +/-2*pi; pitch within +/-(pi/2 - 0.05) to stay off the RPY singularity.
        """
        return self.plant.GetPositionLowerLimits(), self.plant.GetPositionUpperLimits()

    def default_q(self) -> np.ndarray:
        """The plant's default positions (base at the world origin, joints at 0), clipped into limits."""
        lower, upper = self.joint_limits()
        return np.clip(self.plant.GetDefaultPositions(), lower, upper)


#: Bump when _central_inertia's arithmetic changes: cached inertias are then recomputed.
INERTIA_CACHE_VERSION = 1


def _spatial_inertia(obj: ObjectModel, cache_dir: str | Path | None = None) -> SpatialInertia:
    """Uniform-density inertia of the object's mesh scaled to its mass, about obj.com_O."""
    I_com = _central_inertia(obj, cache_dir)
    inertia = RotationalInertia(I_com[0, 0], I_com[1, 1], I_com[2, 2], I_com[0, 1], I_com[0, 2], I_com[1, 2])
    return SpatialInertia.MakeFromCentralInertia(obj.mass, obj.com_O, inertia)


def _central_inertia(obj: ObjectModel, cache_dir: str | Path | None) -> np.ndarray:
    """(3, 3) kg m^2 about obj.com_O, cached as npz keyed by (mesh digest, mass, com, versions).

    trimesh's mass properties of the 15k-face bowl cost ~15 ms (twice: volume, then at the
    scaled density), a third of building the scene; the mesh is loaded only on a miss.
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


def _base_body(plant: MultibodyPlant, instance: ModelInstanceIndex, path: Path) -> RigidBody | None:
    """The robot's root body (not the child of any joint), or None if it is attached to world."""
    bodies = plant.GetBodyIndices(instance)
    if not bodies:
        raise ModelError(f"robot description {str(path)!r} has no links; a robot needs at least one "
                         "link with collision meshes")
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(instance)}
    roots = [plant.get_body(b) for b in bodies if b not in children]
    if len(roots) > 1:
        raise ModelError(f"robot description {str(path)!r} has {len(roots)} root links "
                         f"({', '.join(b.name() for b in roots)}); one tree is accepted")
    return roots[0] if roots else None


def build_scene(robot: RobotModel, obj: ObjectModel, X_WO: RigidTransform | None = None, *,
                time_step: float = 0.0, register_object_collision: bool = False,
                cache_dir: str | Path | None = None) -> Scene:
    """Build plant + scene graph with the robot (floating if asked) and the object welded at X_WO.

    The object's mesh is always visual geometry and is collision geometry only when
    register_object_collision (so robot self-collision queries do not see it by default).
    Gravity is -9.8 m/s^2 along world z. The plant is finalized and the diagram built.
    cache_dir: where the object's parsed mesh and inertia are cached (default as for
    cache.default_cache_dir()).
    """
    X_WO = RigidTransform() if X_WO is None else X_WO
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    try:
        instances = Parser(plant).AddModels(str(robot.description_path))
    except Exception as e:  # Drake reports parse errors as RuntimeError with its own message
        raise ModelError(f"robot description {str(robot.description_path)!r} could not be parsed: {e}") from e
    if len(instances) != 1:
        raise ModelError(f"robot description {str(robot.description_path)!r} defines {len(instances)} models; "
                         "exactly one is accepted")
    robot_instance = instances[0]
    base = _base_body(plant, robot_instance, robot.description_path)
    if robot.floating_base:
        if base is None:
            raise ModelError(f"robot description {str(robot.description_path)!r} joins its root link to "
                             "world; the grasp moves the robot on a floating base it adds itself: remove "
                             "that joint (or the world link) from the description")
        child = base.body_frame()
        if any(robot.base_frame_rpy):
            child = plant.AddFrame(FixedOffsetFrame(
                "floating_base_frame", base.body_frame(),
                RigidTransform(RotationMatrix(RollPitchYaw(robot.base_frame_rpy)), np.zeros(3))))
        joint = plant.AddJoint(RpyFloatingJoint(FLOATING_JOINT_NAME, plant.world_frame(), child))
        pitch = math.pi / 2 - BASE_PITCH_MARGIN
        joint.set_position_limits([-BASE_ANGLE_LIMIT, -pitch, -BASE_ANGLE_LIMIT, -np.inf, -np.inf, -np.inf],
                                  [BASE_ANGLE_LIMIT, pitch, BASE_ANGLE_LIMIT, np.inf, np.inf, np.inf])
    elif base is not None:
        plant.WeldFrames(plant.world_frame(), base.body_frame())
    if base is None:  # attached to world by its own description: report its first body
        base = plant.get_body(plant.GetBodyIndices(robot_instance)[0])
    instance_name = obj.name if not plant.HasModelInstanceNamed(obj.name) else f"{obj.name}_object"
    object_instance = plant.AddModelInstance(instance_name)
    object_body = plant.AddRigidBody(obj.name, object_instance, _spatial_inertia(obj, cache_dir))
    plant.WeldFrames(plant.world_frame(), object_body.body_frame(), X_WO)
    plant.RegisterVisualGeometry(object_body, RigidTransform(), Mesh(str(obj.mesh_path)), f"{obj.name}_visual",
                                 np.array([0.75, 0.8, 0.9, 0.6]))
    if register_object_collision:
        plant.RegisterCollisionGeometry(object_body, RigidTransform(), Mesh(str(obj.mesh_path)),
                                        f"{obj.name}_collision", CoulombFriction(obj.friction, obj.friction))
    plant.mutable_gravity_field().set_gravity_vector(np.array(GRAVITY_W))
    plant.Finalize()
    diagram = builder.Build()
    inspector = scene_graph.model_inspector()
    contact_links = []
    for index in plant.GetBodyIndices(robot_instance):
        body = plant.get_body(index)
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(geometry_id)
            if isinstance(shape, (Mesh, Convex)) and shape.source().is_path():
                contact_links.append(ContactLink(body, Path(shape.source().path()),
                                                 inspector.GetPoseInFrame(geometry_id)))
    return Scene(diagram=diagram, plant=plant, scene_graph=scene_graph, robot_instance=robot_instance,
                 object_instance=object_instance, robot=robot, object=obj, X_WO=X_WO,
                 contact_links=contact_links, base_body=base, object_body=object_body)
