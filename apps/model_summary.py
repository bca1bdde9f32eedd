"""Print a summary of a robot and an object as loaded into a Drake scene (python -m apps.model_summary).

A smoke test of the models: links, joints, the q vector and its limits, the object's mass,
centre of mass, size and friction, and its mesh and surface point cloud.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from pydrake.math import RigidTransform

from sipcc_drake.geometry import load_mesh, load_point_cloud
from sipcc_drake.grasp.settings import DiscretizationSettings
from sipcc_drake.models import OBJECTS, build_scene, resolve_object, resolve_robot


def main(argv: list[str] | None = None) -> int:
    """Print the model summary; returns the process exit code."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robot", default="gripper", help="built-in robot name or .urdf/.sdf path")
    parser.add_argument("--package-path", action="append", default=[], metavar="NAME=DIR",
                        help="folder of a package the robot's package://NAME/... URIs name (repeatable)")
    parser.add_argument("--object", default="wineglass", help=f"one of {', '.join(OBJECTS)} or a file")
    parser.add_argument("--cloud-res", "--spacing", dest="cloud_res", type=float,
                        default=DiscretizationSettings().cloud_res,
                        help="point cloud spacing, m (paper: 1 mm; --spacing is the older spelling)")
    args = parser.parse_args(argv)

    robot = resolve_robot(args.robot, package_paths=args.package_path)
    obj = resolve_object(args.object)
    scene = build_scene(robot, obj, RigidTransform())
    plant = scene.plant
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(scene.robot_instance)]
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(scene.robot_instance)]
    print(f"robot {robot.name}: {robot.description_path}")
    print(f"  {len(bodies)} links: {', '.join(b.name() for b in bodies)}")
    print(f"  {len(joints)} joints ({sum(j.num_positions() > 0 for j in joints)} moving), "
          f"{len(scene.contact_links)} collision meshes, total mass "
          f"{sum(b.default_mass() for b in bodies):.3f} kg")
    print(f"  q has {plant.num_positions()} entries (floating base: {robot.floating_base}):")
    lower, upper = scene.joint_limits()
    for name, lo, hi in zip(scene.q_names(), lower, upper):
        unit = "m" if name in ("base_x", "base_y", "base_z") else "deg"
        show = (lambda v: f"{v:8.2f}") if unit == "m" else (lambda v: f"{math.degrees(v):8.2f}")
        print(f"    {name:18s} [{show(lo)}, {show(hi)}] {unit}")
    for c in robot.couplings:
        print(f"  coupling: {c.joint} = {c.multiplier:g} * {c.mimicked_joint} + {c.offset:g}")

    mesh = load_mesh(obj.mesh_path)
    cloud = load_point_cloud(obj.mesh_path, args.cloud_res)
    print(f"object {obj.name}: {obj.mesh_path}")
    print(f"  mass {obj.mass:g} kg, com_O {np.round(obj.com_O, 5).tolist()} m, friction {obj.friction:g}")
    print(f"  size (x, y, z) {np.round(mesh.extents, 4).tolist()} m, {len(mesh.faces)} faces, "
          f"area {mesh.area:.4f} m^2, volume {mesh.volume:.3e} m^3, watertight {mesh.is_watertight}")
    print(f"  point cloud: {len(cloud)} points at {args.cloud_res * 1000:g} mm spacing")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
