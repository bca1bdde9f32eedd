"""Object surface point clouds: near-uniform samples with outward normals (paper: 1 mm).

The object's index set Y is this cloud: each point is a candidate contact point. Samples
form a blue-noise (Poisson-disk) set: random area-weighted oversampling, then a maximal
independent set of the "closer than 0.85 spacing" graph (parallel Luby rounds), which
keeps nearest-neighbour distances within about 0.85..1.2 spacing (median ~0.95).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.geometry import cache
from sipcc_drake.geometry.mesh_io import load_mesh, mesh_identity
from sipcc_drake.memory import format_bytes, memory_budget, round_up

if TYPE_CHECKING:
    import trimesh
    from scipy.spatial import cKDTree

logger = logging.getLogger(__name__)

#: Bump when the sampling changes (invalidates cached clouds).
CLOUD_FORMAT_VERSION = 2

#: Default cloud resolution (target spacing of the samples), metres (the paper's 1 mm).
DEFAULT_CLOUD_RES = 1e-3

#: Candidates per final point before thinning, and the exclusion radius / spacing.
_OVERSAMPLING = 2.5
_EXCLUSION = 0.85

#: Faces meeting at a crease sharper than this do not share vertex normals, degrees.
_CREASE_ANGLE_DEG = 30.0


@dataclass(eq=False)
class ObjectPointCloud:
    """Surface samples of an object in some frame F (object frame O, or world W).

    points: (N, 3) float64, metres. normals: (N, 3) float64 unit outward normals.
    cloud_res: the cloud resolution, the target distance between neighbouring samples, metres
    (the same name from sipcc-grasp's ``--cloud-res`` down to here).
    """

    points: np.ndarray
    normals: np.ndarray
    cloud_res: float
    _tree: cKDTree | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.points = np.ascontiguousarray(self.points, dtype=np.float64).reshape(-1, 3)
        self.normals = np.ascontiguousarray(self.normals, dtype=np.float64).reshape(-1, 3)
        if self.points.shape != self.normals.shape:
            raise InputError(
                f"ObjectPointCloud: points {self.points.shape} and normals "
                f"{self.normals.shape} must have the same (N, 3) shape"
            )
        self.cloud_res = float(self.cloud_res)

    def __len__(self) -> int:
        return self.points.shape[0]

    @property
    def tree(self) -> cKDTree:
        """KD-tree over the points (built on first use, then kept)."""
        if self._tree is None:
            from scipy.spatial import cKDTree  # slow to import, and a warm grasp solve never asks

            self._tree = cKDTree(self.points)
        return self._tree

    def nearest(self, p: np.ndarray, k: int = 1) -> np.ndarray:
        """Indices of the k points nearest p, (3,) -> (k,) or (M, 3) -> (M, k), nearest first."""
        p = np.asarray(p, dtype=np.float64)
        k = int(min(max(k, 1), len(self)))
        _, idx = self.tree.query(p, k=[*range(1, k + 1)])
        return np.asarray(idx, dtype=np.int64)

    def within_radius(self, p: np.ndarray, r: float) -> np.ndarray:
        """Sorted indices of the points within distance r (metres) of p (3,), (M,) int."""
        idx = self.tree.query_ball_point(np.asarray(p, dtype=np.float64).reshape(3), r)
        return np.sort(np.asarray(idx, dtype=np.int64))

    def transformed(self, X_WF: object) -> ObjectPointCloud:
        """The same cloud expressed in W, given the pose X_WF of its frame (RigidTransform or 4x4)."""
        T = X_WF.GetAsMatrix4() if hasattr(X_WF, "GetAsMatrix4") else np.asarray(X_WF, float)
        R, t = T[:3, :3], T[:3, 3]
        return ObjectPointCloud(self.points @ R.T + t, self.normals @ R.T, self.cloud_res)


def _corner_normals(mesh: trimesh.Trimesh) -> np.ndarray:
    """(F, 3, 3) normal at each face corner: the area-weighted mean normal of the faces
    around that vertex reachable without crossing a crease sharper than 30 degrees."""
    from scipy.sparse import coo_matrix  # only sampling (a cold cache) needs these
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(mesh.faces)
    n_faces = len(faces)
    fn = np.asarray(mesh.face_normals)
    weighted = fn * np.asarray(mesh.area_faces)[:, None]
    adjacency = np.asarray(mesh.face_adjacency)  # (E, 2) faces sharing an edge
    edges = np.asarray(mesh.face_adjacency_edges)  # (E, 2) the shared vertices
    smooth = np.asarray(mesh.face_adjacency_angles) < np.radians(_CREASE_ANGLE_DEG)
    adjacency, edges = adjacency[smooth], edges[smooth]
    # corner id = 3 * face + position of the vertex in the face
    def corner(f: np.ndarray, v: np.ndarray) -> np.ndarray:
        return 3 * f + np.argmax(faces[f] == v[:, None], axis=1)

    rows, cols = [], []
    for k in range(2):
        v = edges[:, k]
        rows.append(corner(adjacency[:, 0], v))
        cols.append(corner(adjacency[:, 1], v))
    rows_a, cols_a = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix(
        (np.ones(rows_a.size, dtype=np.int8), (rows_a, cols_a)), shape=(3 * n_faces, 3 * n_faces)
    )
    _, group = connected_components(graph, directed=False)
    sums = np.zeros((group.max() + 1, 3))
    np.add.at(sums, group, np.repeat(weighted, 3, axis=0))
    out = sums[group]
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    out = np.where(norm > 0, out / np.maximum(norm, 1e-300), np.repeat(fn, 3, axis=0))
    return out.reshape(n_faces, 3, 3)


def _thin(points: np.ndarray, normals: np.ndarray, radius: float, rng: np.random.Generator) -> np.ndarray:
    """Mask of a maximal set of points no two closer than radius (same-side pairs only)."""
    from scipy.spatial import cKDTree  # only sampling (a cold cache) needs it

    n = points.shape[0]
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    a, b = pairs[:, 0], pairs[:, 1]
    # points on the two faces of a thin wall do not exclude each other
    same_side = np.einsum("ij,ij->i", normals[a], normals[b]) > -0.5
    a, b = a[same_side], b[same_side]
    priority = rng.permutation(n)
    alive = np.ones(n, dtype=bool)
    kept = np.zeros(n, dtype=bool)
    while True:
        live = alive[a] & alive[b]
        a, b = a[live], b[live]
        if a.size == 0:
            return kept | alive
        best = priority.copy()
        np.maximum.at(best, a, priority[b])
        np.maximum.at(best, b, priority[a])
        win = alive & (best == priority)
        kept |= win
        alive &= ~win
        alive[b[win[a]]] = False
        alive[a[win[b]]] = False


#: Peak memory of sample_point_cloud, bytes per target point (mesh area / cloud_res^2): the
#: oversampled candidates, their triangles and corner normals, the KD-tree and its pairs.
#: Measured on the sphere (area 0.0498 m^2): 1031 B between 0.5 and 0.35 mm (0.20 and 0.41
#: million target points, 0.13 and 0.26 million kept: ~1.63 kB per point kept), rounded up.
#: A whole cold sipcc-grasp run peaks there too (1.60 kB per point kept); a warm one holds
#: about 0.28 kB per point.
SAMPLING_BYTES_PER_POINT = 1100


def check_sampling_memory(area: float, cloud_res: float) -> None:
    """InputError when sampling a surface of area m^2 at cloud_res m would not fit in memory.

    The message gives the estimate, the budget and the finest spacing that fits (see
    sipcc_drake.memory for where the budget comes from and SIPCC_DRAKE_MEMORY_LIMIT).
    """
    n_target = area / cloud_res**2
    need = n_target * SAMPLING_BYTES_PER_POINT
    budget, source = memory_budget()
    if budget is None or need <= budget:
        return
    finest = round_up(math.sqrt(area * SAMPLING_BYTES_PER_POINT / max(budget, 1)))
    raise InputError(
        f"point cloud spacing {cloud_res:g} m on a surface of {area:.3g} m^2 needs about "
        f"{format_bytes(need)} of memory to sample (~{n_target:.3g} points at "
        f"{SAMPLING_BYTES_PER_POINT} B each), more than the budget of {format_bytes(budget)} ({source}); "
        f"the finest spacing that fits is {finest:.2g} m"
    )


def sample_point_cloud(
    mesh: trimesh.Trimesh, cloud_res: float = DEFAULT_CLOUD_RES, *, seed: int = 0
) -> ObjectPointCloud:
    """Near-uniform surface samples of a closed mesh, in the mesh frame.

    cloud_res: the cloud resolution, target nearest-neighbour distance, metres (> 0). Normals are interpolated
    from vertex normals on smooth parts and follow each face across creases sharper than
    30 degrees. Deterministic for a given seed.
    """
    cloud_res = float(cloud_res)
    if not np.isfinite(cloud_res) or cloud_res <= 0.0:
        raise InputError(f"cloud_res (the point cloud spacing) must be a positive number of metres, "
                         f"got {cloud_res!r}")
    n_target = mesh.area / cloud_res**2
    check_sampling_memory(mesh.area, cloud_res)
    rng = np.random.default_rng(seed)
    n = max(int(np.ceil(_OVERSAMPLING * n_target)), 16)
    area = np.asarray(mesh.area_faces)
    face = np.searchsorted(np.cumsum(area), rng.random(n) * area.sum()).clip(0, len(area) - 1)
    r = rng.random((n, 2))
    flip = r.sum(axis=1) > 1.0
    r[flip] = 1.0 - r[flip]
    bary = np.column_stack([1.0 - r[:, 0] - r[:, 1], r[:, 0], r[:, 1]])  # (n, 3)
    tri = np.asarray(mesh.triangles)[face]  # (n, 3, 3)
    points = np.einsum("nc,nck->nk", bary, tri)
    normals = np.einsum("nc,nck->nk", bary, _corner_normals(mesh)[face])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    keep = _thin(points, normals, _EXCLUSION * cloud_res, rng)
    return ObjectPointCloud(points[keep], normals[keep], cloud_res)


#: Number of clouds sampled (not loaded) by load_point_cloud in this process.
build_count = 0


def load_point_cloud(
    mesh_or_path: trimesh.Trimesh | str | Path,
    cloud_res: float = DEFAULT_CLOUD_RES,
    *,
    seed: int = 0,
    cache_dir: str | Path | None = None,
) -> ObjectPointCloud:
    """sample_point_cloud, cached as .npz keyed by (mesh digest, cloud_res, seed, version).

    A path is loaded as by load_mesh (its parse cached in cache_dir too). cache_dir defaults
    as for load_signed_distance_field. Logs at INFO built or loaded.
    """
    global build_count
    cloud_res = float(cloud_res)
    if not np.isfinite(cloud_res) or cloud_res <= 0.0:
        raise InputError(f"cloud_res (the point cloud spacing) must be a positive number of metres, "
                         f"got {cloud_res!r}")
    # a path is keyed by its digest from the mesh cache: its Trimesh is built only to sample
    mesh, name, digest = mesh_identity(mesh_or_path, cache_dir)
    key = cache.cache_key("cloud", digest, cloud_res, int(seed), CLOUD_FORMAT_VERSION)
    path = cache.resolve_cache_dir(cache_dir) / f"cloud_{key}.npz"
    arrays = cache.try_load_npz(path)
    # the cache file's key stays "spacing" (a file format: renaming it would orphan every cache)
    if arrays is not None and {"points", "normals", "spacing"} <= arrays.keys():
        logger.info("point cloud of %s loaded from %s", name, path)
        return ObjectPointCloud(arrays["points"], arrays["normals"], float(arrays["spacing"]))
    if mesh is None:
        mesh = load_mesh(mesh_or_path, cache_dir=cache_dir)
    t0 = time.perf_counter()
    cloud = sample_point_cloud(mesh, cloud_res, seed=seed)
    build_count += 1
    stored = cache.store_npz(
        path, points=cloud.points, normals=cloud.normals, spacing=np.array(cloud.cloud_res)
    )
    logger.info(
        "point cloud of %s sampled (%d points at %.2g m) in %.2f s, %s %s",
        name, len(cloud), cloud_res, time.perf_counter() - t0,
        "cached at" if stored else "not cached at", path,
    )
    return cloud

