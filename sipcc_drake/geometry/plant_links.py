"""Which closed mesh collides for which body of a MultibodyPlant, and where (X_BG).

RobotObjectDistance takes (body, X_BG) pairs and one SDF per pair; this reads them off a
plant registered with a SceneGraph, so callers need not re-parse URDFs. Every collision
geometry of the bodies asked for becomes one link: a mesh or convex file (at any scale, any
format trimesh reads, repaired or replaced by its hull if not closed) and the primitives box,
sphere, cylinder and capsule, each as a closed OBJ (geometry.contact_meshes). A body with
several collision geometries gives several links. Shapes that cannot be made a closed mesh
(half-spaces, ellipsoids) are left out with a warning naming body and geometry.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import Box, Capsule, Convex, Cylinder, Mesh, SceneGraph, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex

from sipcc_drake.errors import ModelError
from sipcc_drake.geometry.contact_meshes import contact_mesh_file
from sipcc_drake.geometry.mesh_io import load_mesh

if TYPE_CHECKING:
    import trimesh

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CollisionMeshLink:
    """One collision geometry G of body B, as a closed mesh.

    body: the Drake body. X_BG: pose of the geometry frame in the body frame.
    mesh_path: a closed, outward-wound mesh file, vertices in G in metres before scaling.
    scale: (3,) per-axis scale (1 for the meshes collision_mesh_links makes: they carry it).
    geometry_name: the SceneGraph name of the geometry. kind: "mesh", "convex", "box",
    "sphere", "cylinder" or "capsule". source_path: the description's own mesh file (None for
    a primitive), of which mesh_path may be a converted, scaled or repaired copy.
    """

    body: object
    X_BG: RigidTransform
    mesh_path: Path
    scale: tuple[float, float, float]
    geometry_name: str = ""
    kind: str = "mesh"
    source_path: Path | None = None

    def load_mesh(self) -> trimesh.Trimesh:
        """The closed mesh in G (scaled), checked as by load_mesh."""
        mesh = load_mesh(self.mesh_path)
        if not np.allclose(self.scale, 1.0):
            mesh = mesh.copy()
            mesh.apply_scale(np.asarray(self.scale, dtype=float))
        return mesh


def _primitive(shape) -> tuple[str, tuple[float, ...]] | None:
    if isinstance(shape, Box):
        return "box", (shape.width(), shape.depth(), shape.height())
    if isinstance(shape, Sphere):
        return "sphere", (shape.radius(),)
    if isinstance(shape, Cylinder):
        return "cylinder", (shape.radius(), shape.length())
    if isinstance(shape, Capsule):
        return "capsule", (shape.radius(), shape.length())
    return None


def collision_mesh_links(
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    bodies: Iterable[object] | None = None,
    *,
    cache_dir: str | Path | None = None,
) -> list[CollisionMeshLink]:
    """The collision geometries of the given bodies (default: all bodies) as closed meshes, in
    body index order, then the body's geometry order (module docstring).

    cache_dir: where converted meshes are written (default cache.default_cache_dir()). Raises
    ModelError for an in-memory mesh, MeshError for a mesh file that cannot be read.
    """
    inspector = scene_graph.model_inspector()
    if bodies is None:
        bodies = [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies())]
    out = []
    for body in bodies:
        for gid in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(gid)
            name = inspector.GetName(gid)
            where = f"{body.name()}/{name}"
            if isinstance(shape, (Mesh, Convex)):
                source = shape.source()
                if not source.is_path():
                    raise ModelError(
                        f"collision geometry {name!r} of body {body.name()!r} "
                        "is an in-memory mesh; a file path is needed to build its SDF"
                    )
                source_path = Path(source.path())
                scale = tuple(float(s) for s in shape.scale3())
                mesh_path = contact_mesh_file(link=where, mesh_path=source_path, scale=scale,
                                              cache_dir=cache_dir)
                kind = "mesh" if isinstance(shape, Mesh) else "convex"
            else:
                primitive = _primitive(shape)
                if primitive is None:
                    logger.warning("collision geometry %r of body %r is a %s: not used as contact "
                                   "geometry (accepted: meshes, boxes, spheres, cylinders, capsules)",
                                   name, body.name(), type(shape).__name__)
                    continue
                mesh_path = contact_mesh_file(link=where, primitive=primitive, cache_dir=cache_dir)
                kind, source_path = primitive[0], None
            out.append(
                CollisionMeshLink(
                    body=body,
                    X_BG=inspector.GetPoseInFrame(gid),
                    mesh_path=mesh_path,
                    scale=(1.0, 1.0, 1.0),
                    geometry_name=name,
                    kind=kind,
                    source_path=source_path,
                )
            )
    return out
