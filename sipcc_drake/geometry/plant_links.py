"""Which mesh collides for which body of a MultibodyPlant, and where (X_BG).

RobotObjectDistance takes (body, X_BG) pairs and one SDF per pair; this reads them off a
plant registered with a SceneGraph, so callers need not re-parse URDFs.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import Convex, Mesh, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex

from sipcc_drake.errors import ModelError
from sipcc_drake.geometry.mesh_io import load_mesh

if TYPE_CHECKING:
    import trimesh


@dataclass(frozen=True)
class CollisionMeshLink:
    """One mesh collision geometry G of body B.

    body: the Drake body. X_BG: pose of the geometry frame in the body frame.
    mesh_path: the mesh file (vertices in G before scaling). scale: (3,) per-axis scale.
    """

    body: object
    X_BG: RigidTransform
    mesh_path: Path
    scale: tuple[float, float, float]

    def load_mesh(self) -> trimesh.Trimesh:
        """The closed mesh in G (scaled), checked as by load_mesh."""
        mesh = load_mesh(self.mesh_path)
        if not np.allclose(self.scale, 1.0):
            mesh = mesh.copy()
            mesh.apply_scale(np.asarray(self.scale, dtype=float))
        return mesh


def collision_mesh_links(
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    bodies: Iterable[object] | None = None,
) -> list[CollisionMeshLink]:
    """Mesh (or Convex) collision geometries of the given bodies (default: all bodies), in
    body index order; other shapes are skipped. Raises ModelError for in-memory meshes."""
    inspector = scene_graph.model_inspector()
    if bodies is None:
        bodies = [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies())]
    out = []
    for body in bodies:
        for gid in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(gid)
            if not isinstance(shape, (Mesh, Convex)):
                continue
            source = shape.source()
            if not source.is_path():
                raise ModelError(
                    f"collision geometry {inspector.GetName(gid)!r} of body {body.name()!r} "
                    "is an in-memory mesh; a file path is needed to build its SDF"
                )
            out.append(
                CollisionMeshLink(
                    body=body,
                    X_BG=inspector.GetPoseInFrame(gid),
                    mesh_path=Path(source.path()),
                    scale=tuple(float(s) for s in shape.scale3()),
                )
            )
    return out

