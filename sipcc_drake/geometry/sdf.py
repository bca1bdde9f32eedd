"""Signed distance fields of robot links on a regular grid (paper: 0.8 mm grids).

The field lives in the link's geometry frame G (the mesh's own coordinates). Values are
stored as float32 at grid nodes (half the memory and bandwidth of float64; 1e-7 relative
rounding is far below the voxel-scale interpolation error) and interpolated trilinearly.
Signed distances are in metres, negative inside the mesh.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sipcc_drake.errors import InputError, MeshError
from sipcc_drake.geometry import cache
from sipcc_drake.geometry.mesh_io import check_mesh, load_mesh, mesh_digest, mesh_identity
from sipcc_drake.memory import format_bytes, memory_budget, round_up

if TYPE_CHECKING:
    import trimesh

logger = logging.getLogger(__name__)

#: Bump when the grid layout or the way values are computed changes (invalidates caches).
SDF_FORMAT_VERSION = 1

#: Default grid spacing, metres (the paper's 0.8 mm).
DEFAULT_RESOLUTION = 8e-4

#: Nodes per igl.signed_distance call (bounds the temporary memory of a build).
_BUILD_CHUNK = 1 << 18

#: Points per vectorized block in queries (temporaries stay in L2 cache).
QUERY_CHUNK = 8192

#: Corner order of a cell: bit 2 -> +x, bit 1 -> +y, bit 0 -> +z.
CORNERS = np.array([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)], dtype=np.int64)


def default_margin(resolution: float) -> float:
    """Grid margin around the mesh bounding box: max(4 voxels, 5 mm), metres."""
    return max(4.0 * resolution, 5e-3)



def interpolate_corners(c: np.ndarray, f: np.ndarray, d: np.ndarray, grad: np.ndarray | None) -> None:
    """Trilinear value and gradient from a cell's 8 corner values, written in place.

    c: (8, n) corner values, corner index 4x + 2y + z. f: (3, n) fractions in the cell.
    d: (n,) out, the value. grad: (3, n) out or None, the gradient in cell units (divide by the
    voxel size for metres). Shared by SignedDistanceField and SignedDistanceFieldSet.
    """
    fx, fy, fz = f
    # lerp along z, then y, then x
    dz = c[1::2] - c[0::2]  # (4, n), rows 2x + y
    cz = dz * fz
    cz += c[0::2]
    dy = cz[1::2] - cz[0::2]  # (2, n), rows x
    cy = dy * fy
    cy += cz[0::2]
    dx = cy[1] - cy[0]
    np.multiply(dx, fx, out=d)
    d += cy[0]
    if grad is not None:
        grad[0] = dx
        np.subtract(dy[1], dy[0], out=grad[1])
        grad[1] *= fx
        grad[1] += dy[0]
        dzy = dz[1::2] - dz[0::2]
        dzy *= fy
        dzy += dz[0::2]
        np.subtract(dzy[1], dzy[0], out=grad[2])
        grad[2] *= fx
        grad[2] += dzy[0]

@dataclass(eq=False)
class SignedDistanceField:
    """Signed distance to a closed mesh on a regular grid, in the mesh frame G.

    origin: (3,) position of node (0, 0, 0) in G, metres. spacing: node spacing, metres.
    shape: (nx, ny, nz) node counts (each >= 2). values: (nx*ny*nz,) float32 signed
    distances at the nodes, C order (index (i*ny + j)*nz + k), negative inside.
    mesh_lower, mesh_upper: (3,) the mesh's axis-aligned bounding box in G, metres.
    digest: the mesh content digest this field was built from ("" if unknown).
    """

    origin: np.ndarray
    spacing: float
    shape: tuple[int, int, int]
    values: np.ndarray
    mesh_lower: np.ndarray
    mesh_upper: np.ndarray
    digest: str = ""

    def __post_init__(self) -> None:
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        self.spacing = float(self.spacing)
        self.shape = tuple(int(s) for s in self.shape)  # type: ignore[assignment]
        if self.spacing <= 0.0 or not np.isfinite(self.spacing):
            raise InputError(f"SignedDistanceField.spacing must be > 0 m, got {self.spacing!r}")
        if len(self.shape) != 3 or min(self.shape) < 2:
            raise InputError(f"SignedDistanceField.shape must be 3 counts >= 2, got {self.shape}")
        self.values = np.ascontiguousarray(self.values, dtype=np.float32).reshape(-1)
        if self.values.size != int(np.prod(self.shape)):
            raise InputError(
                f"SignedDistanceField.values has {self.values.size} entries, "
                f"shape {self.shape} needs {int(np.prod(self.shape))}"
            )
        self.mesh_lower = np.asarray(self.mesh_lower, dtype=np.float64).reshape(3)
        self.mesh_upper = np.asarray(self.mesh_upper, dtype=np.float64).reshape(3)
        nx, ny, nz = self.shape
        self._strides = np.array([ny * nz, nz, 1], dtype=np.int64)
        self._offsets = (CORNERS @ self._strides).astype(np.int64)
        self._offsets_col = self._offsets[:, None]
        self._inv_h = 1.0 / self.spacing
        self._origin_col = self.origin[:, None]
        self._max_cell_col = (np.array(self.shape, dtype=np.float64) - 1.0)[:, None]
        self._max_base_col = (np.array(self.shape, dtype=np.int64) - 2)[:, None]

    # ------------------------------------------------------------------ geometry
    @property
    def lower(self) -> np.ndarray:
        """(3,) lowest grid corner in G, metres."""
        return self.origin.copy()

    @property
    def upper(self) -> np.ndarray:
        """(3,) highest grid corner in G, metres."""
        return self.origin + self.spacing * (np.array(self.shape, dtype=np.float64) - 1.0)

    @property
    def center(self) -> np.ndarray:
        """(3,) centre of the mesh bounding box in G, metres."""
        return 0.5 * (self.mesh_lower + self.mesh_upper)

    @property
    def radius(self) -> float:
        """Radius of the sphere about `center` that contains the mesh, metres."""
        return float(0.5 * np.linalg.norm(self.mesh_upper - self.mesh_lower))

    @property
    def nbytes(self) -> int:
        """Memory held by the grid values, bytes."""
        return int(self.values.nbytes)

    # ------------------------------------------------------------------ queries
    def distance(self, p_GQ: np.ndarray) -> np.ndarray:
        """Signed distance of points, (N, 3) metres in G -> (N,) metres, negative inside.

        Trilinear inside the grid; outside it a positive lower bound of the true distance
        (see distance_and_gradient), continuous across the grid boundary.
        """
        return self._evaluate(p_GQ, want_gradient=False)[0]

    def distance_and_gradient(self, p_GQ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (N,) and its gradient (N, 3) w.r.t. p_GQ, both in G.

        The gradient array is a transposed (3, N) buffer (Fortran-ordered); use it as any
        (N, 3) array, or np.ascontiguousarray if C order matters.

        The gradient is the exact gradient of the trilinear interpolant, so finite
        differences of `distance` agree with it. Outside the grid (p != c = clamp(p)) the
        value is max(sqrt(d(c)^2 + |p - c|^2), distance from p to the mesh bounding box):
        both are lower bounds of the true distance (the mesh lies in the grid box, so
        (p - c).(m - c) <= 0 for every mesh point m), and both grow away from the link.
        """
        return self._evaluate(p_GQ, want_gradient=True)  # type: ignore[return-value]

    def _evaluate(
        self, p_GQ: np.ndarray, want_gradient: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        p = np.asarray(p_GQ, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            p = p.reshape(-1, 3)
        n = p.shape[0]
        d = np.empty(n)
        grad = np.empty((3, n)) if want_gradient else None
        # chunks small enough for the temporaries to stay in cache
        for start in range(0, n, QUERY_CHUNK):
            stop = min(start + QUERY_CHUNK, n)
            self._evaluate_chunk(
                p[start:stop], d[start:stop], None if grad is None else grad[:, start:stop]
            )
        return d, (None if grad is None else grad.T)

    def _evaluate_chunk(self, p: np.ndarray, d: np.ndarray, grad: np.ndarray | None) -> None:
        """Fill d (n,) and grad (3, n) for points p (n, 3); arrays are laid out (3, n) or
        (8, n) so every row a numpy call touches is contiguous."""
        n = p.shape[0]
        u = np.empty((3, n))
        np.subtract(p.T, self._origin_col, out=u)
        u *= self._inv_h  # grid coordinates
        uc = np.clip(u, 0.0, self._max_cell_col)  # clamped to the grid box
        base = uc.astype(np.int64)  # floor, as uc >= 0
        np.minimum(base, self._max_base_col, out=base)
        f = uc - base  # (3, n) position in the cell, [0, 1]
        flat = base[0] * self._strides[0]
        flat += base[1] * self._strides[1]
        flat += base[2]
        c = np.take(self.values, self._offsets_col + flat).astype(np.float64)  # (8, n)
        interpolate_corners(c, f, d, grad)
        if grad is not None:
            grad *= self._inv_h
        outside = np.flatnonzero(np.any(u != uc, axis=0))
        if outside.size:
            self._outside(p, u, uc, outside, d, grad)

    def _outside(
        self,
        p: np.ndarray,
        u: np.ndarray,
        uc: np.ndarray,
        idx: np.ndarray,
        d: np.ndarray,
        grad: np.ndarray | None,
    ) -> None:
        """Replace values (and gradients) of points outside the grid by lower bounds.

        p (n, 3); u, uc (3, n) grid coordinates and their clamped values; grad (3, n).
        """
        po = p[idx]
        clamped = (u[:, idx] != uc[:, idx]).T
        e = np.where(clamped, (u[:, idx] - uc[:, idx]).T * self.spacing, 0.0)  # p - clamp(p)
        dc = np.maximum(d[idx], 0.0)
        d_clamp = np.sqrt(dc * dc + np.einsum("ij,ij->i", e, e))
        # p minus its closest point on the mesh bounding box
        eb = np.maximum(po - self.mesh_upper, 0.0) + np.minimum(po - self.mesh_lower, 0.0)
        d_box = np.sqrt(np.einsum("ij,ij->i", eb, eb))
        use_box = d_box > d_clamp
        d[idx] = np.where(use_box, d_box, d_clamp)
        if grad is not None:
            g = grad[:, idx].T
            g[clamped] = 0.0  # clamped coordinates do not move the clamped point
            g_clamp = (dc[:, None] * g + e) / np.maximum(d_clamp, 1e-300)[:, None]
            g_box = eb / np.maximum(d_box, 1e-300)[:, None]
            grad[:, idx] = np.where(use_box[:, None], g_box, g_clamp).T

    # ------------------------------------------------------------------ build / io
    @classmethod
    def from_mesh(
        cls,
        mesh: trimesh.Trimesh,
        resolution: float = DEFAULT_RESOLUTION,
        margin: float | None = None,
    ) -> SignedDistanceField:
        """Build the grid from a closed mesh: exact signed distance at every node (libigl).

        resolution: node spacing, metres (> 0). margin: grid extension beyond the mesh
        bounding box on every side, metres (default max(4 voxels, 5 mm)). The sign uses
        libigl's pseudonormal test, which needs a closed, consistently wound mesh.
        """
        import igl  # only a build needs libigl (it imports scipy.sparse)

        resolution, margin = _check_resolution(resolution, margin)
        mesh = check_mesh(mesh, name="SignedDistanceField.from_mesh")
        lo, hi = np.asarray(mesh.bounds[0], float), np.asarray(mesh.bounds[1], float)
        origin = lo - margin
        shape = _grid_shape(hi - lo, resolution, margin)
        n_nodes = int(np.prod(shape))
        if n_nodes > 2e8:
            raise InputError(
                f"resolution {resolution} m gives {n_nodes} grid nodes for a mesh of extents "
                f"{np.round(hi - lo, 4).tolist()} m; use a coarser resolution"
            )
        _check_build_memory(hi - lo, resolution, margin)
        V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        F = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        t0 = time.perf_counter()
        values = np.empty(n_nodes, dtype=np.float32)
        nx, ny, nz = shape
        sign_type = igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
        for start in range(0, n_nodes, _BUILD_CHUNK):
            k = np.arange(start, min(start + _BUILD_CHUNK, n_nodes), dtype=np.int64)
            P = np.empty((k.size, 3), dtype=np.float64)
            P[:, 0] = k // (ny * nz)
            P[:, 1] = (k // nz) % ny
            P[:, 2] = k % nz
            P *= resolution
            P += origin
            try:
                S = igl.signed_distance(P, V, F, sign_type=sign_type)[0]
            except Exception as e:
                raise MeshError(f"libigl signed_distance failed: {e}") from e
            values[start : start + k.size] = S
        logger.debug(
            "SDF build: %d nodes %s at %.2g m in %.2f s", n_nodes, shape, resolution,
            time.perf_counter() - t0,
        )
        return cls(origin, resolution, shape, values, lo, hi, mesh_digest(mesh))  # type: ignore[arg-type]

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The arrays that save() writes (and from_arrays reads)."""
        return {
            "version": np.array(SDF_FORMAT_VERSION),
            "origin": self.origin,
            "spacing": np.array(self.spacing),
            "shape": np.array(self.shape, dtype=np.int64),
            "values": self.values,
            "mesh_lower": self.mesh_lower,
            "mesh_upper": self.mesh_upper,
            "digest": np.array(self.digest),
        }

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray]) -> SignedDistanceField:
        """Inverse of to_arrays; raises InputError for another format version."""
        if int(a["version"]) != SDF_FORMAT_VERSION:
            raise InputError(f"SDF format version {int(a['version'])} != {SDF_FORMAT_VERSION}")
        return cls(
            a["origin"], float(a["spacing"]), tuple(a["shape"].tolist()), a["values"],
            a["mesh_lower"], a["mesh_upper"], str(a["digest"]),
        )


#: Peak memory of building and caching a field, bytes per grid node: the float32 values, and
#: the copy np.lib.format makes of them when the entry is saved. Measured on the gripper's
#: palm at 0.6 and 0.4 mm (10.9 and 36.4 million nodes): 3.9 B per node built, 7.8 with the
#: save, plus ~50 MB for the build's blocks of query points. The field then holds 4 B a node.
SDF_BUILD_BYTES_PER_NODE = 8


def _grid_shape(extents: np.ndarray, resolution: float, margin: float) -> tuple[int, int, int]:
    """Nodes per axis of a grid over a box of extents (3,) m grown by margin m on every side."""
    return tuple(int(s) for s in np.ceil((np.asarray(extents) + 2.0 * margin) / resolution).astype(int) + 1)


def _check_build_memory(extents: np.ndarray, resolution: float, margin: float) -> None:
    """Raise InputError when building a field at resolution would not fit in memory.

    The budget is sipcc_drake.memory's; the message names the estimate and the finest
    resolution that fits.
    """
    n_nodes = int(np.prod(_grid_shape(extents, resolution, margin)))
    need = n_nodes * SDF_BUILD_BYTES_PER_NODE
    budget, source = memory_budget()
    if budget is None or need <= budget:
        return
    lo, hi = resolution, max(margin, resolution) * 1e3  # bisect on the resolution that fits
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if np.prod(_grid_shape(extents, mid, max(margin, mid))) * SDF_BUILD_BYTES_PER_NODE <= budget:
            hi = mid
        else:
            lo = mid
    raise InputError(
        f"SDF resolution {resolution:g} m on a mesh of extents {np.round(extents, 4).tolist()} m needs "
        f"about {format_bytes(need)} of memory to build ({n_nodes:.3g} nodes at "
        f"{SDF_BUILD_BYTES_PER_NODE} B each), more than the budget of {format_bytes(budget)} ({source}); "
        f"the finest resolution that fits is {round_up(hi):.2g} m"
    )


def _check_resolution(resolution: float, margin: float | None) -> tuple[float, float]:
    resolution = float(resolution)
    if not np.isfinite(resolution) or resolution <= 0.0:
        raise InputError(f"SDF resolution must be a positive number of metres, got {resolution!r}")
    if margin is None:
        margin = default_margin(resolution)
    margin = float(margin)
    if not np.isfinite(margin) or margin < resolution:
        raise InputError(
            f"SDF margin must be >= the resolution ({resolution} m), got {margin!r}"
        )
    return resolution, margin


#: Number of fields built (not loaded) by load_signed_distance_field in this process.
build_count = 0


def load_signed_distance_field(
    mesh_or_path: trimesh.Trimesh | str | Path,
    resolution: float = DEFAULT_RESOLUTION,
    cache_dir: str | Path | None = None,
    margin: float | None = None,
) -> SignedDistanceField:
    """The SDF of a mesh, built once and cached as .npz keyed by mesh content.

    Key: (mesh digest, resolution, margin, SDF_FORMAT_VERSION). A path is loaded as by
    load_mesh (its parse cached in cache_dir too). cache_dir defaults to
    $SIPCC_DRAKE_CACHE, else $XDG_CACHE_HOME/sipcc_drake, else ~/.cache/sipcc_drake.
    Logs at INFO whether the field was built or loaded.
    """
    global build_count
    resolution, margin = _check_resolution(resolution, margin)
    # a path is keyed by its digest from the mesh cache: its Trimesh is built only to build
    mesh, name, digest = mesh_identity(mesh_or_path, cache_dir)
    key = cache.cache_key("sdf", digest, resolution, margin, SDF_FORMAT_VERSION)
    path = cache.resolve_cache_dir(cache_dir) / f"sdf_{key}.npz"
    arrays = cache.try_load_npz(path)
    if arrays is not None:
        try:
            sdf = SignedDistanceField.from_arrays(arrays)
            if sdf.digest == digest:
                logger.info("SDF of %s loaded from %s", name, path)
                return sdf
        except (InputError, KeyError, ValueError) as e:
            logger.warning("cached SDF %s unusable (%s); rebuilding", path, e)
    if mesh is None:
        mesh = load_mesh(mesh_or_path, cache_dir=cache_dir)
    t0 = time.perf_counter()
    try:
        sdf = SignedDistanceField.from_mesh(mesh, resolution, margin)
    except InputError as e:  # too fine a grid for this mesh: say which mesh
        raise InputError(f"{name}: {e}") from e
    build_count += 1
    stored = cache.store_npz(path, **sdf.to_arrays())
    logger.info(
        "SDF of %s built (%s nodes, %.1f MB) in %.2f s, %s %s",
        name, "x".join(map(str, sdf.shape)), sdf.nbytes / 1e6, time.perf_counter() - t0,
        "cached at" if stored else "not cached at", path,
    )
    return sdf
