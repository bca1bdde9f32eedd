"""Helpers shared by the geometry tests: small meshes, a toy plant, the gripper."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RpyFloatingJoint

from sipcc_drake.geometry import (
    RobotObjectDistance,
    SignedDistanceField,
    load_point_cloud,
    load_signed_distance_field,
    sample_point_cloud,
)
from sipcc_drake.geometry.plant_links import collision_mesh_links

REPO = Path(__file__).resolve().parents[2]
GRIPPER_URDF = REPO / "models" / "gripper" / "gripper.urdf"
WINEGLASS_OBJ = REPO / "models" / "objects" / "wineglass.obj"


def capsule_mesh() -> trimesh.Trimesh:
    """Capsule along z: radius 15 mm, cylinder 50 mm."""
    return trimesh.creation.capsule(height=0.05, radius=0.015, count=[32, 32])


def box_mesh() -> trimesh.Trimesh:
    """Box 40 x 30 x 20 mm (sharp edges)."""
    return trimesh.creation.box((0.04, 0.03, 0.02))


def ring_mesh() -> trimesh.Trimesh:
    """A thick ring (non-convex): radii 10 and 25 mm, height 15 mm."""
    return trimesh.creation.annulus(r_min=0.01, r_max=0.025, height=0.015, sections=64)


MESHES = {"capsule": capsule_mesh, "box": box_mesh, "ring": ring_mesh}


def grid_fraction(sdf, p_G: np.ndarray) -> np.ndarray:
    """(N, 3) fractional position of points inside their grid cells."""
    u = (np.asarray(p_G) - sdf.origin) / sdf.spacing
    return u - np.floor(u)


def away_from_cell_faces(sdf, p_G: np.ndarray, margin: float = 0.05) -> np.ndarray:
    """(N,) mask of points inside the grid and not within `margin` cells of a cell face,
    where the trilinear interpolant is smooth (finite differences are exact there)."""
    f = grid_fraction(sdf, p_G)
    inside = np.all((p_G > sdf.lower) & (p_G < sdf.upper), axis=1)
    return inside & np.all((f > margin) & (f < 1.0 - margin), axis=1)


def toy_plant(tmp_path: Path):
    """A 7-dof toy hand: box palm on an RpyFloatingJoint, one capsule finger (revolute),
    OBJ collision meshes written to tmp_path, the finger mesh posed off its body frame.

    Returns (plant, links [(body, X_BG)], meshes [trimesh in G]).
    """
    palm = box_mesh()
    finger = capsule_mesh()
    finger.apply_scale(0.5)
    finger.apply_translation([0.0, 0.0, 0.02])
    palm.export(tmp_path / "palm.obj")
    finger.export(tmp_path / "finger.obj")
    inertial = (
        '<inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" '
        'ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    urdf = f"""<robot name="toy">
  <link name="palm">{inertial}
    <collision><geometry><mesh filename="{tmp_path}/palm.obj"/></geometry></collision></link>
  <link name="finger">{inertial}
    <collision><origin xyz="0 0.002 0.003" rpy="0.2 0 0.1"/>
      <geometry><mesh filename="{tmp_path}/finger.obj"/></geometry></collision></link>
  <joint name="knuckle" type="revolute"><parent link="palm"/><child link="finger"/>
    <origin xyz="0.015 0 0.01"/><axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5"/></joint>
</robot>"""
    path = tmp_path / "toy.urdf"
    path.write_text(urdf)
    plant, scene_graph = floating_plant(path, "palm")
    links = [
        (plant.GetBodyByName("palm"), RigidTransform()),
        (plant.GetBodyByName("finger"), RigidTransform(RollPitchYaw(0.2, 0.0, 0.1), [0, 0.002, 0.003])),
    ]
    return plant, scene_graph, links, [palm, finger]


def floating_plant(urdf: Path, root: str) -> tuple[MultibodyPlant, SceneGraph]:
    """The robot of ``urdf`` with an RpyFloatingJoint "base" at its link ``root``, finalised:
    (plant, scene_graph)."""
    plant = MultibodyPlant(0.0)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    Parser(plant).AddModels(str(urdf))
    plant.AddJoint(RpyFloatingJoint("base", plant.world_frame(), plant.GetBodyByName(root).body_frame()))
    plant.Finalize()
    return plant, scene_graph


def gripper_plant():
    """The project's gripper URDF on an RpyFloatingJoint base: (plant, scene_graph)."""
    return floating_plant(GRIPPER_URDF, "palm")


def toy_sphere_distance(tmp_path: Path):
    """The toy hand (1 mm SDFs) and a 30 mm sphere's 1.5 mm cloud centred 50 mm above the world
    origin: (RobotObjectDistance, scene_graph)."""
    plant, scene_graph, links, meshes = toy_plant(tmp_path)
    sdfs = [SignedDistanceField.from_mesh(m, 1e-3) for m in meshes]
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    cloud_W = sample_point_cloud(sphere, 1.5e-3).transformed(RigidTransform([0.0, 0.0, 0.05]))
    return RobotObjectDistance(plant, links, sdfs, cloud_W), scene_graph


def gripper_glass_distance(cache_dir: Path) -> RobotObjectDistance:
    """The gripper's collision meshes (2 mm SDFs) and the wine glass's 2 mm cloud, cached in
    cache_dir."""
    plant, scene_graph = gripper_plant()
    found = collision_mesh_links(plant, scene_graph)
    sdfs = [load_signed_distance_field(f.load_mesh(), 2e-3, cache_dir=cache_dir) for f in found]
    cloud = load_point_cloud(WINEGLASS_OBJ, 2e-3, cache_dir=cache_dir)
    return RobotObjectDistance(plant, [(f.body, f.X_BG) for f in found], sdfs, cloud)


requires_gripper = pytest.mark.skipif(
    not (GRIPPER_URDF.is_file() and WINEGLASS_OBJ.is_file()),
    reason="models/gripper/gripper.urdf or models/objects/wineglass.obj not present",
)
