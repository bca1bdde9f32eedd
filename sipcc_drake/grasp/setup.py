"""Everything a grasp solve precomputes: scene, object cloud, link SDFs, distance queries."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform

from sipcc_drake.errors import ModelError
from sipcc_drake.geometry.edge_probes import NO_EDGE, edge_probes, edge_samples
from sipcc_drake.geometry.mesh_io import load_mesh_arrays, load_mesh_bounds, mesh_volume_and_area
from sipcc_drake.geometry.point_cloud import ObjectPointCloud, load_point_cloud
from sipcc_drake.geometry.robot_distance import RobotObjectDistance
from sipcc_drake.geometry.sdf import SignedDistanceField, load_signed_distance_field
from sipcc_drake.geometry.sdf_budget import SdfBudget, link_resolutions
from sipcc_drake.grasp.settings import GraspSettings
from sipcc_drake.gravity import GRAVITY_W
from sipcc_drake.models import ObjectModel, RobotModel, Scene, build_scene
from sipcc_drake.models.self_collision import ignore_pairs

logger = logging.getLogger(__name__)


@dataclass
class GraspSetup:
    """A robot, an object fixed in the world, and the geometry SIPCC queries.

    cloud_W: the object's surface samples in world. link_names[i], link_meshes[i]
    and sdfs[i] describe contact link i (its SDF is in the mesh frame G, posed
    X_BG in its body). com_W: (3,) m. gravity_W: (3,) m/s^2. wall_thickness: m, 2 * volume /
    area of the object's mesh, the thickness of a shell with its volume and area (a thin-walled
    bowl: 3 mm; a solid ball of radius r: 2r/3). object_size: m, the diagonal of the mesh's
    bounding box in its own frame (the length that scales torques in the success test).
    """

    scene: Scene
    settings: GraspSettings
    cloud_W: ObjectPointCloud
    sdfs: list[SignedDistanceField]
    link_names: list[str]
    link_meshes: list[Path]
    distance: RobotObjectDistance
    friction: float
    mass: float
    com_W: np.ndarray
    #: link_geometries[i]: the SceneGraph name of contact link i's collision geometry (a body
    #: with several collision geometries gives several contact links of the same link_names).
    link_geometries: list[str] = field(default_factory=list)
    #: sdf_resolutions[i]: the voxel size of sdfs[i], m (coarser than asked for big links when
    #: the robot's grids would exceed the SdfBudget).
    sdf_resolutions: list[float] = field(default_factory=list)
    gravity_W: np.ndarray = field(default_factory=lambda: np.array(GRAVITY_W))
    wall_thickness: float = float("inf")
    object_size: float = float("nan")
    setup_times: dict[str, float] = field(default_factory=dict)
    #: indices into link_names of the links that must stay clear of the object: they keep the
    #: object out like any contact link, but carry no force (a hand description's
    #: clear_link_names; grasp.problem gives their index points a zero force cone)
    clear_links: tuple[int, ...] = ()
    #: (a, b) link pairs whose self-collision this setup filtered out of the scene graph: found
    #: touching in the rest postures and declared (models.self_collision)
    self_collision_ignored: list[tuple[str, str]] = field(default_factory=list)
    #: what the hand description (given or inferred) made of the case, for the result's
    #: settings.hand (None: the robot's grasp sidecar was used, or none)
    hand_report: dict | None = None
    #: the cache folder this setup's geometry was built in (None: geometry.cache's default);
    #: geometry built later for it (the feature rows' object SDF) goes there too
    cache_dir: Path | None = None
    #: (N,) int per cloud point: its probe point's cloud index when it lies near a sharp edge of
    #: the object (geometry.edge_probes, EdgeContactSettings), else NO_EDGE (-1) or NO_PROBE (-2)
    edge_probes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: (K, 3) m, points along the object's sharp edges in W, a quarter cloud spacing apart
    edge_points_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def plant(self):
        """The scene's MultibodyPlant."""
        return self.scene.plant

    @property
    def num_links(self) -> int:
        """Number of contact links L."""
        return len(self.link_names)


def build_grasp_setup(
    robot: RobotModel,
    obj: ObjectModel,
    X_WO: RigidTransform,
    settings: GraspSettings = GraspSettings(),
    *,
    cache_dir: str | Path | None = None,
    seed: int = 0,
    contact_link_names: list[str] | None = None,
    base_reference_R_W: np.ndarray | None = None,
    sdf_budget: SdfBudget | None = None,
    clear_link_names: list[str] | None = None,
    self_collision_ignore: Callable[[Scene], list[tuple[str, str]]] | None = None,
    scene: Scene | None = None,
) -> GraspSetup:
    """Load the models, sample the object, and build (or load cached) link SDFs.

    base_reference_R_W: (3, 3) rotation the floating base's angles are measured about
    (models.build_scene; None: world). sdf_budget: grid nodes the links may take (default
    SdfBudget()); links are built at settings.discretization.sdf_res while they fit,
    the largest coarser otherwise (geometry.sdf_budget), each coarsened one logged.
    contact_link_names: the links that may carry force (None: every link with collision
    geometry); the collision geometries of the others are named in one warning.
    clear_link_names: links that must stay clear of the object and carry no force
    (GraspSetup.clear_links). self_collision_ignore(scene): the link pairs to filter out of the
    scene's self-collision before any query is made (models.self_collision). scene: a scene
    already built by models.build_scene for this robot, object, X_WO and base reference (no
    diagram context of it created yet), used instead of building another.
    """
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    if scene is None:
        scene = build_scene(robot, obj, X_WO, cache_dir=cache_dir, base_reference_R_W=base_reference_R_W)
    ignored = list(self_collision_ignore(scene)) if self_collision_ignore is not None else []
    if ignored:
        ignore_pairs(scene, ignored)
    times["scene_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    disc = settings.discretization
    # by path: a warm cache then needs no parsed mesh (load_point_cloud checks it, watertight)
    cloud_O = load_point_cloud(obj.mesh_path, disc.cloud_res, seed=seed, cache_dir=cache_dir)
    cloud_W = cloud_O.transformed(X_WO)
    vertices, faces = load_mesh_arrays(obj.mesh_path, cache_dir=cache_dir)
    volume, area = mesh_volume_and_area(vertices, faces)
    object_size = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    edge = settings.edge_contact
    probes = edge_probes(cloud_O.points, cloud_O.normals, vertices, faces,
                         edge.radius_spacings * disc.cloud_res, edge.probe_spacings * disc.cloud_res,
                         edge.sharp_angle_deg)
    edge_points_O, _ = edge_samples(vertices, faces, 0.25 * disc.cloud_res, edge.sharp_angle_deg)
    X_WO_matrix = X_WO.GetAsMatrix4()
    edge_points_W = edge_points_O @ X_WO_matrix[:3, :3].T + X_WO_matrix[:3, 3]
    times["cloud_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    links, sdfs, names, meshes = [], [], [], []
    candidates = list(scene.contact_links)
    if not candidates:
        raise ModelError(
            f"robot description {str(robot.description_path)!r} has no collision mesh on any link; "
            "contact needs at least one link with <collision> geometry: a mesh file (OBJ, STL, PLY, DAE) "
            "or a box, sphere, cylinder or capsule"
        )
    geometry_names = list(scene.contact_geometry_names) or [""] * len(candidates)
    clear = set(clear_link_names or ())
    if contact_link_names is not None:
        contact_link_names = list(contact_link_names) + sorted(clear - set(contact_link_names))
    known = {link.body.name() for link in candidates}
    if clear - known:
        raise ModelError(f"clear links {sorted(clear - known)} are not collision-mesh links of {robot.name}; "
                         f"known: {sorted(known)}")
    if contact_link_names is not None:
        unknown = sorted(set(contact_link_names) - known)
        if unknown:
            raise ModelError(
                f"contact links {unknown} are not collision-mesh links of {robot.name}; "
                f"known: {sorted(known)}"
            )
        wanted = set(contact_link_names)
        unused = sorted({link.body.name() for link in candidates if link.body.name() not in wanted})
        if unused:
            logger.warning("%s: the collision geometry of %d bodies not among its contact links is not "
                           "used as contact geometry: %s", robot.name, len(unused), ", ".join(unused))
        kept = [i for i, link in enumerate(candidates) if link.body.name() in wanted]
        candidates = [candidates[i] for i in kept]
        geometry_names = [geometry_names[i] for i in kept]
        if not candidates:
            raise ModelError(f"contact_links of {robot.name} is empty; name at least one of {sorted(known)}")
    # Links sharing a mesh file (the gripper's 13 links use 5) share one field: it is only read.
    distinct = list(dict.fromkeys(Path(link.mesh_path) for link in candidates))
    bounds = [load_mesh_bounds(path, cache_dir=cache_dir) for path in distinct]
    resolutions = dict(zip(distinct, link_resolutions([hi - lo for lo, hi in bounds], disc.sdf_res,
                                                      sdf_budget)))
    coarser = {path: h for path, h in resolutions.items() if h > disc.sdf_res}
    if coarser:
        logger.warning("%s: %d of %d link SDFs coarser than %.3g m to stay within the grid budget "
                       "(%s): up to %.3g m", robot.name, len(coarser), len(distinct), disc.sdf_res,
                       sdf_budget or SdfBudget(), max(coarser.values()))
    fields: dict[Path, SignedDistanceField] = {}
    sdf_resolutions = []
    for (body, mesh_path, X_BG), geometry in zip(candidates, geometry_names):
        key = Path(mesh_path)
        if key not in fields:
            fields[key] = load_signed_distance_field(key, resolutions[key], cache_dir=cache_dir)
        sdfs.append(fields[key])
        sdf_resolutions.append(resolutions[key])
        links.append((body, X_BG))
        names.append(body.name())
        meshes.append(Path(mesh_path))
    link_geometries = geometry_names
    clear_links = tuple(i for i, name in enumerate(names) if name in clear)
    times["sdf_s"] = time.perf_counter() - t0

    distance = RobotObjectDistance(scene.plant, links, sdfs, cloud_W)
    friction = obj.friction if settings.contact.friction is None else settings.contact.friction
    com_W = X_WO.multiply(np.asarray(obj.com_O, dtype=float))
    if np.any(probes != NO_EDGE):
        logger.info("grasp setup: %d cloud points near the object's sharp edges (%d without a probe)",
                    int(np.sum(probes != NO_EDGE)), int(np.sum(probes < NO_EDGE)))
    logger.info(
        "grasp setup: %d cloud points, %d contact links, times %s",
        len(cloud_W.points),
        len(names),
        {k: round(v, 3) for k, v in times.items()},
    )
    return GraspSetup(
        scene=scene,
        settings=settings,
        cloud_W=cloud_W,
        sdfs=sdfs,
        link_names=names,
        link_meshes=meshes,
        link_geometries=link_geometries,
        sdf_resolutions=sdf_resolutions,
        distance=distance,
        friction=float(friction),
        mass=float(obj.mass),
        com_W=np.asarray(com_W, dtype=float).reshape(3),
        wall_thickness=2.0 * volume / area,
        object_size=object_size,
        setup_times=times,
        clear_links=clear_links,
        self_collision_ignored=ignored,
        cache_dir=None if cache_dir is None else Path(cache_dir),
        edge_probes=probes,
        edge_points_W=edge_points_W,
    )

