"""Preparing a big robot from example-robot-data: cold (empty geometry cache) and warm, in seconds.

The robot is given as the package installed it (default: the Unitree G1 with its Dex3-1 hands,
52 collision meshes, half of them open), every link a contact link, the requested SDF voxel
0.8 mm (the per-link grid budget, geometry.sdf_budget, coarsens the big links). Cold: a fresh
temporary cache, so the URDF copy, the OBJ conversions, the closed contact meshes, the object
cloud and every SDF are built; warm: the same again with that cache. Reported: wall clock and
this process's CPU seconds of each (the machine may be shared: CPU time is the figure to
compare), the grid nodes, the finest and coarsest link resolution, peak memory. Target (issue
15): cold at most 120 s.

Run: .venv/bin/python benchmarks/robot_prepare.py [--robot robots/...urdf] [--object big_sphere]
     [--gate [PCT]] [--write-baseline]
"""

from __future__ import annotations

import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _report import Metric, finish, make_parser, peak_rss_mb
from pydrake.math import RigidTransform

from sipcc_drake.grasp.settings import GraspSettings
from sipcc_drake.grasp.setup import build_grasp_setup
from sipcc_drake.models import resolve_object, resolve_robot

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from example_robots import SHARE  # noqa: E402

TARGET_S = 120.0
DEFAULT_ROBOT = "g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf"


def prepare(urdf: Path, obj: str, cache: Path) -> tuple[float, float, object]:
    """(wall s, CPU s, GraspSetup) of resolve_robot + build_grasp_setup with the given cache."""
    wall, cpu = time.perf_counter(), time.process_time()
    robot = resolve_robot(urdf, cache_dir=cache)
    setup = build_grasp_setup(robot, resolve_object(obj, cache_dir=cache), RigidTransform([0.3, 0.0, 1.0]),
                              GraspSettings(), cache_dir=cache)
    return time.perf_counter() - wall, time.process_time() - cpu, setup


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="URDF path below example-robot-data's robots/")
    parser.add_argument("--object", default="big_sphere")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    if SHARE is None:
        print("robot_prepare: the pip package example-robot-data is not installed; skipped")
        return 0
    urdf = SHARE / "robots" / args.robot
    with tempfile.TemporaryDirectory(prefix="sipcc_robot_prepare_") as folder:
        cold_wall, cold_cpu, setup = prepare(urdf, args.object, Path(folder))
        warm_wall, warm_cpu, _ = prepare(urdf, args.object, Path(folder))
    grids = {id(s): s for s in setup.sdfs}.values()
    nodes = float(sum(np.prod(s.shape) for s in grids))
    print(f"{urdf.name}: {setup.num_links} contact links, {len(grids)} grids; cold {cold_wall:.1f} s wall "
          f"({cold_cpu:.1f} s CPU; target {TARGET_S:g} s), warm {warm_wall:.1f} s ({warm_cpu:.1f} s CPU)")
    metrics = [
        Metric("cold_cpu_s", cold_cpu, "s", note=f"target {TARGET_S:g} s"),
        Metric("cold_wall_s", cold_wall, "s", better=None, note="shared machine: see cold_cpu_s"),
        Metric("warm_cpu_s", warm_cpu, "s"),
        Metric("warm_wall_s", warm_wall, "s", better=None),
        Metric("sdf_nodes", nodes, "nodes", better=None),
        Metric("sdf_resolution_min_m", min(setup.sdf_resolutions), "m", better=None),
        Metric("sdf_resolution_max_m", max(setup.sdf_resolutions), "m", better=None),
        Metric("peak_rss_mb", peak_rss_mb(), "MB"),
    ]
    return finish("robot_prepare", metrics, args)


if __name__ == "__main__":
    sys.exit(main())
