"""What a hold check simulates, read from a grasp result or built by hand (tests).

A ``HoldScene`` is engine-neutral: plain paths, 4x4 poses and numpy arrays. Every engine builds
its own model from it (sipcc_drake/physics/engine_contract.md).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.gravity import GRAVITY_W

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class HoldObject:
    """The held object: a rigid body with a closed triangle mesh (SI units).

    name: label.
    mesh_path: closed, outward-wound triangle mesh (.obj; .stl and .ply are read through trimesh
        by engines that need it), vertices in the object frame O.
    X_WO: (4, 4) pose of O in W at the start.
    mass: kg.
    com_O: (3,) centre of mass in O, m.
    inertia_com_O: (3, 3) rotational inertia about the centre of mass, axes of O, kg*m^2.
    """

    name: str
    mesh_path: Path
    X_WO: np.ndarray
    mass: float
    com_O: np.ndarray
    inertia_com_O: np.ndarray

    @property
    def com_W(self) -> np.ndarray:
        """(3,) centre of mass in W at the start, m."""
        return self.X_WO[:3, :3] @ self.com_O + self.X_WO[:3, 3]


@dataclass(frozen=True)
class HoldLink:
    """A robot link that may touch the object: its collision mesh and where it is.

    name: the link's (body's) name in the URDF.
    mesh_path: closed triangle mesh of the link, vertices in the link's geometry (mesh) frame G.
    X_WG: (4, 4) pose of G in W at q (with the body's pose X_WB, X_BG = X_WB^-1 X_WG), read
        from the result's ``X_WG`` (or ``X_WL``, its first name, in results written before it).
    """

    name: str
    mesh_path: Path
    X_WG: np.ndarray


@dataclass(frozen=True)
class HoldContact:
    """A contact force of the result: the force the robot applies ON THE OBJECT (W, SI).

    link: the touching link's name; point_W: (3,) m; force_W: (3,) N.
    distance_m: the point's signed distance to the link in the result (negative inside), m; nan
        when not known. Not simulated: it tells how far the solver's contact stood off its link.
    """

    link: str
    point_W: np.ndarray
    force_W: np.ndarray
    distance_m: float = math.nan


@dataclass(frozen=True)
class HoldRobot:
    """The robot: a URDF, welded at its base pose, held at joint positions q.

    urdf: path of the URDF (its meshes relative to it, or package:// resolved by the parser).
    X_WBase: (4, 4) pose in W of the URDF's root link.
    joint_positions: {joint name: value} for every moving joint, rad or m (joints not named are
        held at 0).
    links: the links that may touch the object, with their collision meshes.
    contacts: the result's contact forces (for the feed-forward torques).
    """

    urdf: Path
    X_WBase: np.ndarray
    joint_positions: dict[str, float]
    links: tuple[HoldLink, ...] = ()
    contacts: tuple[HoldContact, ...] = ()


@dataclass(frozen=True)
class HoldScene:
    """Everything a hold check simulates (engine_contract.md).

    object: the held object. robot: None for an object alone (free fall).
    gravity_W: (3,) m/s^2. friction: Coulomb coefficient mu (static = dynamic) of every
    robot-object contact. source: where the scene came from (a file name), for messages.
    squeeze: the robot presses with a robust result's squeeze (the result names hold_contacts,
    grasp/squeeze.py): its joints are held with HoldSettings' squeeze gains (HoldSettings.held_as).
    """

    object: HoldObject
    robot: HoldRobot | None
    gravity_W: np.ndarray = field(default_factory=lambda: np.array(GRAVITY_W))
    friction: float = 0.7
    source: str = "<scene>"
    squeeze: bool = False

    @property
    def weight_N(self) -> float:
        """M |g|, N."""
        return float(self.object.mass * np.linalg.norm(self.gravity_W))


def mesh_inertia(mesh_path: Path, mass: float, com_O: np.ndarray) -> np.ndarray:
    """(3, 3) inertia of a uniform-density solid mesh of the given mass about com_O, O axes, kg*m^2.

    The mesh's own centroid may differ from com_O (a declared centre of mass): the inertia
    about the centroid is moved to com_O by the parallel-axis theorem.
    """
    import trimesh

    try:
        mesh = trimesh.load(str(mesh_path), force="mesh", process=True)
    except Exception as e:  # trimesh raises many kinds
        raise InputError(f"object.mesh: cannot read {mesh_path}: {e}") from e
    volume = float(mesh.volume)
    if not math.isfinite(volume) or volume <= 0.0:
        raise InputError(
            f"object.mesh: {mesh_path} encloses no positive volume ({volume}); need a closed, "
            "outward-wound mesh"
        )
    mesh.density = mass / volume
    centroid = np.asarray(mesh.center_mass, dtype=float)
    inertia_centroid = np.asarray(mesh.moment_inertia, dtype=float)  # about the centroid
    d = np.asarray(com_O, dtype=float) - centroid
    return inertia_centroid + mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def make_object(name: str, mesh_path: Path | str, X_WO, mass: float, com_O=None) -> HoldObject:
    """Make a HoldObject with its inertia from the mesh (uniform density); com_O defaults to the centroid."""
    import trimesh

    mesh_path = Path(mesh_path)
    X_WO = np.asarray(X_WO, dtype=float)
    if com_O is None:
        com_O = np.asarray(trimesh.load(str(mesh_path), force="mesh").center_mass, dtype=float)
    com_O = np.asarray(com_O, dtype=float)
    return HoldObject(name, mesh_path, X_WO, float(mass), com_O, mesh_inertia(mesh_path, mass, com_O))


def scene_from_result(result: dict | str | Path) -> HoldScene:
    """Read the HoldScene of a sipcc-grasp result (docs/result_schema.md): a dict or a JSON file's path.

    Raises InputError naming the field (or file) that is missing or malformed.
    """
    source = "<result>"
    if not isinstance(result, dict):
        source = str(result)
        try:
            result = json.loads(Path(result).read_text())
        except OSError as e:
            raise InputError(f"{source}: cannot read: {e}") from e
        except json.JSONDecodeError as e:
            raise InputError(f"{source}: not JSON: {e}") from e
        if not isinstance(result, dict):
            raise InputError(f"{source}: a result is a JSON object, got {type(result).__name__}")
    reader = _Fields(result, source)
    obj = reader.get("object", dict)
    mesh_path = reader.path(obj, "object.mesh")
    X_WO = reader.pose(obj, "object.X_WO")
    mass = reader.positive(obj, "object.mass")
    com_W = reader.vector(obj, "object.com_W")
    com_O = X_WO[:3, :3].T @ (com_W - X_WO[:3, 3])
    hold_object = HoldObject(
        name=str(obj.get("name", "object")),
        mesh_path=mesh_path,
        X_WO=X_WO,
        mass=mass,
        com_O=com_O,
        inertia_com_O=mesh_inertia(mesh_path, mass, com_O),
    )
    robot = reader.get("robot", dict)
    urdf = reader.path(robot, "robot.urdf")
    parsed = robot.get("parsed_urdf")  # the copy the solve parsed (package URIs resolved, OBJ meshes)
    if isinstance(parsed, str) and parsed != str(urdf) and Path(parsed).is_file():
        urdf = Path(parsed)
    base = reader.get("base", dict)
    position = reader.vector(base, "base.position")
    quat = reader.vector(base, "base.quaternion_wxyz", size=4)
    X_WBase = np.eye(4)
    X_WBase[:3, :3] = _rotation_from_quaternion(quat, f"{source}: base.quaternion_wxyz")
    X_WBase[:3, 3] = position
    q = reader.get("q", dict)
    joint_positions = {}
    for name, value in q.items():
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"{source}: q.{name} must be a finite number, got {value!r}")
        joint_positions[str(name)] = float(value)
    links = []
    for i, entry in enumerate(reader.get("links", list)):
        where = f"links[{i}]"
        if not isinstance(entry, dict) or "name" not in entry:
            raise InputError(f"{source}: {where} must be an object with a name, mesh and X_WG (or X_WL)")
        pose_key = "X_WG" if "X_WG" in entry else "X_WL"  # X_WL: results written before X_WG
        links.append(HoldLink(str(entry["name"]), reader.path(entry, f"{where}.mesh"),
                              reader.pose(entry, f"{where}.{pose_key}")))
    link_names = {link.name for link in links}
    contacts = []
    # a robust grasp names the field to press with (grasp/squeeze.py); a plain one its contacts
    key = "hold_contacts" if "hold_contacts" in result else "contacts"
    for i, entry in enumerate(reader.get(key, list)):
        where = f"{key}[{i}]"
        if not isinstance(entry, dict) or "link" not in entry:
            raise InputError(f"{source}: {where} must be an object with link, point_W and force_W")
        if entry["link"] not in link_names:
            raise InputError(
                f"{source}: {where}.link {entry['link']!r} is not one of links[].name "
                f"({', '.join(sorted(link_names))})"
            )
        contacts.append(
            HoldContact(
                str(entry["link"]),
                reader.vector(entry, f"{where}.point_W"),
                reader.vector(entry, f"{where}.force_W"),
                _number_or_nan(entry.get("distance")),
            )
        )
    gravity = reader.vector(result, "gravity_W")
    friction = reader.positive(result, "friction")
    return HoldScene(
        object=hold_object,
        robot=HoldRobot(urdf, X_WBase, joint_positions, tuple(links), tuple(contacts)),
        gravity_W=gravity,
        friction=friction,
        source=source,
        squeeze=key == "hold_contacts",
    )


class _Fields:
    """Reads fields of a result dict, raising InputError that names the field."""

    def __init__(self, data: dict, source: str):
        self.data = data
        self.source = source

    def _lookup(self, container: dict, name: str):
        key = name.rsplit(".", 1)[-1]
        if not isinstance(container, dict) or key not in container:
            raise InputError(f"{self.source}: missing field {name}")
        return container[key]

    def get(self, name: str, kind: type):
        value = self._lookup(self.data, name)
        if not isinstance(value, kind):
            raise InputError(
                f"{self.source}: field {name} must be a JSON {kind.__name__}, got {type(value).__name__}"
            )
        return value

    def vector(self, container: dict, name: str, size: int = 3) -> np.ndarray:
        value = self._lookup(container, name)
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as e:
            raise InputError(f"{self.source}: field {name} must be {size} numbers, got {value!r}") from e
        if array.shape != (size,) or not np.all(np.isfinite(array)):
            raise InputError(f"{self.source}: field {name} must be {size} finite numbers, got {value!r}")
        return array

    def pose(self, container: dict, name: str) -> np.ndarray:
        value = self._lookup(container, name)
        try:
            X = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as e:
            raise InputError(f"{self.source}: field {name} must be a 4x4 pose, got {value!r}") from e
        if X.shape != (4, 4) or not np.all(np.isfinite(X)):
            raise InputError(f"{self.source}: field {name} must be a 4x4 pose of finite numbers")
        R = X[:3, :3]
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0.0:
            raise InputError(f"{self.source}: field {name} has a rotation block that is not a rotation")
        return X

    def positive(self, container: dict, name: str) -> float:
        value = self._lookup(container, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
            raise InputError(f"{self.source}: field {name} must be a positive number, got {value!r}")
        return float(value)

    def path(self, container: dict, name: str) -> Path:
        value = self._lookup(container, name)
        if not isinstance(value, str) or not value:
            raise InputError(f"{self.source}: field {name} must be a file path, got {value!r}")
        path = Path(value)
        if not path.is_file():
            raise InputError(f"{self.source}: field {name}: no such file {path}")
        return path


def _number_or_nan(value) -> float:
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else math.nan


def _rotation_from_quaternion(wxyz: np.ndarray, where: str) -> np.ndarray:
    norm = float(np.linalg.norm(wxyz))
    if norm < 1e-9:
        raise InputError(f"{where} is the zero quaternion")
    w, x, y, z = wxyz / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def links_near_object(scene: HoldScene, distance_m: float, samples_per_link: int = 2000) -> list[HoldLink]:
    """Return the robot's links whose posed mesh comes within distance_m of the posed object mesh.

    A link carrying one of the result's contact forces is always kept. Distance is measured from
    the link's vertices and an even surface sample (samples_per_link points, seed 0) to the
    object's surface, and from the object's vertices to the link's surface; exact to the sample's
    spacing, which is enough for a margin of centimetres. Returns the links in scene order.
    """
    import igl
    import trimesh

    if scene.robot is None:
        return []
    loaded = set(contact.link for contact in scene.robot.contacts)
    obj_mesh = _posed_mesh(scene.object.mesh_path, scene.object.X_WO, "object.mesh")
    V_obj = np.ascontiguousarray(obj_mesh.vertices, dtype=float)
    F_obj = np.ascontiguousarray(obj_mesh.faces, dtype=np.int64)
    unsigned = igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_UNSIGNED
    near = []
    for link in scene.robot.links:
        if link.name in loaded:
            near.append(link)
            continue
        mesh = _posed_mesh(link.mesh_path, link.X_WG, f"links[{link.name}].mesh")
        lo, hi = mesh.bounds
        olo, ohi = obj_mesh.bounds
        if np.any(lo - distance_m > ohi) or np.any(olo - distance_m > hi):
            continue  # bounding boxes apart by more than the margin
        points = np.vstack(
            [mesh.vertices, trimesh.sample.sample_surface_even(mesh, samples_per_link, seed=0)[0]]
        )
        d_link, _, _, _ = igl.signed_distance(
            np.ascontiguousarray(points, dtype=float), V_obj, F_obj, unsigned
        )
        d_obj, _, _, _ = igl.signed_distance(
            V_obj,
            np.ascontiguousarray(mesh.vertices, dtype=float),
            np.ascontiguousarray(mesh.faces, dtype=np.int64),
            unsigned,
        )
        if min(np.abs(d_link).min(), np.abs(d_obj).min()) <= distance_m:
            near.append(link)
    return near


def _posed_mesh(path: Path, X_WF: np.ndarray, field_name: str):
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh", process=True)
    except Exception as e:  # trimesh raises many kinds
        raise InputError(f"{field_name}: cannot read {path}: {e}") from e
    mesh.apply_transform(X_WF)
    return mesh
