"""Geometry benchmark: link SDF builds, lookups, point clouds, deepest points (gripper x wine glass).

Measures, at the paper's discretisation (0.8 mm link grids, 1 mm object cloud):
SDF build time per gripper link mesh (cold, in a temporary cache directory) and the warm
load of all 13 link grids; distance_and_gradient lookups per second (batches of 1e5
points, one core: the lookup is plain numpy, no BLAS threads involved); cloud sampling
time and size for the wine glass; RobotObjectDistance.deepest_points for all 13 links
against the glass cloud (median of 50 configurations around the close start) and
distances() with q-gradients; peak memory. Prints a table, writes
benchmarks/results/geometry.json, compares with benchmarks/baselines/geometry.json.

Run: .venv/bin/python benchmarks/geometry.py [--gate [PCT]] [--write-baseline]
"""

from __future__ import annotations

import sys
import tempfile
import time

import numpy as np
from _report import Metric, finish, make_parser, peak_rss_mb
from scipy.spatial import cKDTree

from sipcc_drake.geometry import (
    RobotObjectDistance,
    load_mesh,
    load_signed_distance_field,
    sample_point_cloud,
)
from sipcc_drake.grasp.starts import PalmSpec, start_configuration
from sipcc_drake.models import build_scene, models_dir, resolve_object, resolve_robot

RESOLUTION = 8e-4
SPACING = 1e-3
BATCH = 100_000


def run_times(fn, repeats: int) -> np.ndarray:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return np.array(times)


def median_time(fn, repeats: int) -> float:
    return float(np.median(run_times(fn, repeats)))


def best_time(fn, repeats: int) -> float:
    """Least time of the repeats: throughput on a shared machine is best read from the fastest."""
    return float(np.min(run_times(fn, repeats)))


def main() -> int:
    parser = make_parser(__doc__)
    parser.add_argument("--configurations", type=int, default=50, help="deepest_points calls timed")
    args = parser.parse_args()
    metrics: list[Metric] = []
    robot = resolve_robot("gripper")
    obj = resolve_object("wineglass")
    scene = build_scene(robot, obj)
    links = scene.contact_links

    # ---- SDF builds, cold, one per distinct mesh; then the warm load of all links
    with tempfile.TemporaryDirectory() as cache:
        sdf_by_mesh = {}
        build_total = 0.0
        for link in links:
            key = str(link.mesh_path)
            if key in sdf_by_mesh:
                continue
            t0 = time.perf_counter()
            sdf = load_signed_distance_field(link.mesh_path, RESOLUTION, cache_dir=cache)
            dt = time.perf_counter() - t0
            build_total += dt
            sdf_by_mesh[key] = sdf
            name = link.mesh_path.stem.replace("_collision", "")
            metrics.append(
                Metric(
                    f"sdf_build_{name}", dt, "s", "lower",
                    f"{'x'.join(map(str, sdf.shape))} nodes, {sdf.nbytes / 1e6:.1f} MB",
                )
            )
        metrics.append(Metric("sdf_build_all_distinct", build_total, "s", "lower", "5 distinct meshes"))
        t0 = time.perf_counter()
        sdfs = [load_signed_distance_field(link.mesh_path, RESOLUTION, cache_dir=cache) for link in links]
        metrics.append(Metric("sdf_load_13_links_warm", time.perf_counter() - t0, "s", "lower"))
    metrics.append(Metric("sdf_memory_13_links", sum(s.nbytes for s in sdfs) / 1e6, "MB", "lower"))

    # ---- lookups on the largest grid (the palm)
    palm = max(sdfs, key=lambda s: s.values.size)
    palm_mesh = load_mesh(next(link.mesh_path for link in links if link.body.name() == "palm"))
    rng = np.random.default_rng(0)
    uniform = rng.uniform(palm.lower, palm.upper, (BATCH, 3))
    near = palm_mesh.sample(BATCH) + rng.normal(scale=2e-3, size=(BATCH, 3))
    for label, points in (("uniform", uniform), ("near_surface", near)):
        dt = best_time(lambda p=points: palm.distance_and_gradient(p), 20)
        metrics.append(Metric(f"lookup_grad_{label}", BATCH / dt / 1e6, "M points/s", "higher", "best of 20"))
    dt = best_time(lambda: palm.distance(near), 20)
    metrics.append(
        Metric("lookup_value_near_surface", BATCH / dt / 1e6, "M points/s", "higher", "best of 20")
    )

    # ---- the object cloud
    glass = load_mesh(obj.mesh_path)
    t0 = time.perf_counter()
    cloud_O = sample_point_cloud(glass, SPACING)
    metrics.append(Metric("cloud_sample_wineglass", time.perf_counter() - t0, "s", "lower"))
    metrics.append(Metric("cloud_points_wineglass", float(len(cloud_O)), "points", None, "paper: 436,804"))
    nn, _ = cKDTree(cloud_O.points).query(cloud_O.points, k=2)
    metrics.append(Metric("cloud_median_nn", float(np.median(nn[:, 1])) * 1e3, "mm", None, "target 1 mm"))
    cloud_W = cloud_O.transformed(scene.X_WO)

    # ---- deepest points around the close start
    distance = RobotObjectDistance(scene.plant, [(link.body, link.X_BG) for link in links], sdfs, cloud_W)
    palm_spec = PalmSpec.load(models_dir() / "gripper" / "gripper.grasp.json")
    com_W = scene.X_WO.multiply(np.asarray(obj.com_O, dtype=float))
    q_close = start_configuration("close", scene, cloud_W.points, com_W, palm_spec)
    lower, upper = scene.joint_limits()
    names = scene.q_names()
    flex = np.array([("proximal" in n or "medial" in n or "distal" in n) for n in names])
    base_xyz = np.array([n in ("base_x", "base_y", "base_z") for n in names])
    configurations = []
    for _ in range(args.configurations):
        q = q_close.copy()
        q[flex] += rng.uniform(0.0, 0.8, flex.sum())  # fingers closing onto the glass
        q[base_xyz] += rng.normal(scale=0.01, size=base_xyz.sum())
        configurations.append(np.clip(q, lower, upper))
    times, touching = [], []
    distance.deepest_points(configurations[0])  # first call builds the KD-tree
    for q in configurations:
        t0 = time.perf_counter()
        _, d = distance.deepest_points(q)
        times.append(time.perf_counter() - t0)
        touching.append(int((d < 1e-3).sum()))
    metrics.append(
        Metric(
            "deepest_points_13_links", float(np.median(times)) * 1e3, "ms", "lower",
            f"median of {len(times)}; p90 {np.percentile(times, 90) * 1e3:.1f} ms; "
            f"links within 1 mm: median {int(np.median(touching))} of 13",
        )
    )
    q_far = start_configuration("far", scene, cloud_W.points, com_W, palm_spec)
    far = [np.clip(q_far + np.where(base_xyz, rng.normal(scale=0.01, size=q_far.size), 0.0), lower, upper)
           for _ in range(args.configurations)]
    times = []
    for q in far:
        t0 = time.perf_counter()
        distance.deepest_points(q)
        times.append(time.perf_counter() - t0)
    metrics.append(
        Metric("deepest_points_13_links_far", float(np.median(times)) * 1e3, "ms", "lower",
               f"median of {len(times)} around the far start")
    )

    # ---- what one solver iteration asks: distances with q-gradients for an index set
    # (100 pairs over all links; kinematics recomputed each call), and one LSO neighbourhood
    index, _ = distance.deepest_points(configurations[0])
    pairs_link = rng.integers(0, len(links), 100)
    pairs_point = np.concatenate(
        [distance.cloud_W.nearest(cloud_W.points[index[k]], 8) for k in range(len(links))]
    )[:100]
    calls = iter(range(10**9))

    def one_distances_call() -> None:
        distance.distances(configurations[next(calls) % len(configurations)], pairs_link, pairs_point)

    dt = median_time(one_distances_call, 50)
    metrics.append(Metric("distances_grad_100_pairs", dt * 1e3, "ms", "lower", "incl. kinematics"))
    dt = median_time(lambda: distance.neighbourhood(configurations[0], 3, index[3], 2000), 50)
    metrics.append(Metric("lso_neighbourhood_2000", dt * 1e3, "ms", "lower", "2,000 nearest + SDF"))

    metrics.append(Metric("peak_rss", peak_rss_mb(), "MB", "lower"))
    return finish("geometry", metrics, args)


if __name__ == "__main__":
    sys.exit(main())
