"""Convex pieces of an object mesh for engines that collide convex shapes only (MuJoCo).

MuJoCo replaces every mesh geom by its convex hull, so a bowl or a wine glass would become a
solid cup: a hand wrapped around the rim would be pushed out of the hull. This module gives
the object as convex pieces:

- a mesh whose volume is (nearly) its hull's volume is convex: it is used as it is, one piece
  (the sphere, the big sphere);
- any other mesh is split by CoACD (Wei et al., SIGGRAPH 2022; pip ``coacd``), threshold 0.02
  by default. That takes many minutes for the wine glass or the bowl (figures:
  benchmarks/baselines/README.md), so the pieces are kept: in a committed sidecar
  next to the mesh (``<mesh stem>.coacd.npz``, made by models/make_coacd.py) for the built-in
  objects, and in the geometry cache folder (sipcc_drake/geometry/cache.py, $SIPCC_DRAKE_CACHE)
  for any other, both keyed on the mesh's content digest, the CoACD parameters and this module's
  format version.

coacd is imported only when a decomposition is really run.
"""

from __future__ import annotations

import importlib.metadata
import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from sipcc_drake.geometry import cache
from sipcc_drake.geometry.mesh_io import load_mesh, mesh_digest
from sipcc_drake.validation import check_fields

logger = logging.getLogger(__name__)

#: Bump when what a pieces entry holds changes.
PIECES_FORMAT_VERSION = 1


@dataclass(frozen=True)
class CoacdSettings:
    """Parameters of a CoACD run (the names of coacd.run_coacd's arguments).

    threshold: concavity threshold, in units of the mesh's bounding-box diagonal (0.02, the
        value issue 13 asks for; CoACD's default is 0.05, too coarse for 3 mm walls).
    preprocess_mode: "auto" remeshes only meshes that are not manifold (ours are).
    resolution: samples of the concavity metric per cut (CoACD's default 2000).
    mcts_nodes, mcts_iterations, mcts_max_depth: CoACD's tree search (its defaults).
    max_convex_hull: at most this many pieces (-1: no limit).
    max_ch_vertex: at most this many vertices per piece (256: MuJoCo's hulls stay small).
    seed: CoACD's random seed, so a rerun gives the same pieces.
    convex_volume_ratio: a mesh whose volume is at least this fraction of its convex hull's
        is treated as convex and not decomposed (0.999: a tessellated sphere is 1.0, the bowl
        0.06).
    """

    threshold: float = 0.02
    preprocess_mode: str = "auto"
    resolution: int = 2000
    mcts_nodes: int = 20
    mcts_iterations: int = 150
    mcts_max_depth: int = 3
    max_convex_hull: int = -1
    max_ch_vertex: int = 256
    seed: int = 0
    convex_volume_ratio: float = 0.999

    def __post_init__(self) -> None:
        check_fields(self, positive=("threshold",), fractions=("convex_volume_ratio",),
                     at_least_one=("resolution", "mcts_nodes", "mcts_iterations", "mcts_max_depth",
                                   "max_ch_vertex"))

    def coacd_arguments(self) -> dict:
        """The keyword arguments of coacd.run_coacd."""
        out = asdict(self)
        out.pop("convex_volume_ratio")
        return out


@dataclass(frozen=True)
class ConvexPieces:
    """An object mesh as convex pieces, in the mesh's own frame (metres).

    pieces: list of (vertices (V, 3) float, faces (F, 3) int) per piece.
    convex: True when the mesh was convex and is its own single piece.
    source: "convex", "cache", "sidecar" or "coacd" (where the pieces came from).
    digest: mesh_digest of the mesh.
    key: the cache key (digest, CoACD parameters, versions).
    seconds: wall time of the CoACD run that made them (0 for a convex mesh), s.
    fit: how well the pieces follow the mesh (piece_fit), {} for a convex mesh.
    """

    pieces: list[tuple[np.ndarray, np.ndarray]]
    convex: bool
    source: str
    digest: str
    key: str
    seconds: float
    fit: dict = field(default_factory=dict)


def volume_hull_ratio(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume of a closed mesh over its convex hull's volume (1 for a convex mesh)."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    hull = mesh.convex_hull.volume
    return float(abs(mesh.volume) / hull) if hull > 0 else 0.0


def pieces_key(digest: str, settings: CoacdSettings) -> str:
    """Cache key of the pieces of the mesh with this digest under these CoACD parameters.

    The coacd version is not part of it: a committed sidecar must stay valid when pip brings a
    newer coacd (the pieces are still a valid decomposition; regenerate on purpose).
    """
    return cache.cache_key("coacd_pieces", PIECES_FORMAT_VERSION, digest,
                            sorted(settings.coacd_arguments().items()))


def sidecar_path(mesh_path: str | Path) -> Path:
    """Where the committed pieces of a mesh live: <dir>/<stem>.coacd.npz."""
    mesh_path = Path(mesh_path)
    return mesh_path.with_name(mesh_path.stem + ".coacd.npz")


def convex_pieces(
    mesh_path: str | Path,
    settings: CoacdSettings | None = None,
    *,
    cache_dir: str | Path | None = None,
    allow_decompose: bool = True,
) -> ConvexPieces:
    """The convex pieces of the closed mesh at mesh_path (see the module docstring).

    Looks in the committed sidecar, then the cache folder (each used only when its key matches);
    runs CoACD (slow) only on a miss, and stores the result in the cache folder.
    allow_decompose=False raises LookupError on a miss instead (for tests and callers with a
    time budget).
    """
    settings = settings or CoacdSettings()
    mesh = load_mesh(mesh_path, cache_dir=cache_dir)
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    digest = mesh_digest(mesh)
    key = pieces_key(digest, settings)
    ratio = volume_hull_ratio(vertices, faces)
    if ratio >= settings.convex_volume_ratio:
        return ConvexPieces([(vertices, faces)], True, "convex", digest, key, 0.0)
    entry = cache.resolve_cache_dir(cache_dir) / "coacd" / f"{key}.npz"
    for source, path in (("sidecar", sidecar_path(mesh_path)), ("cache", entry)):  # both keyed
        stored = _read_pieces(path, key)
        if stored is not None:
            logger.debug("convex pieces of %s from %s (%s)", mesh_path, source, path)
            pieces, seconds, fit = stored
            return ConvexPieces(pieces, False, source, digest, key, seconds, fit)
    if not allow_decompose:
        raise LookupError(f"no cached CoACD pieces of {mesh_path} (key {key}); run models/make_coacd.py")
    logger.info("CoACD decomposition of %s (volume/hull %.3f, threshold %g): this can take ~15 min",
                mesh_path, ratio, settings.threshold)
    start = time.perf_counter()
    pieces = _rounded(decompose(vertices, faces, settings))
    seconds = time.perf_counter() - start
    fit = piece_fit(vertices, faces, pieces)
    logger.info("CoACD: %d pieces in %.0f s; they stand up to %.2f mm off the surface", len(pieces), seconds,
                fit["outside_max_m"] * 1e3)
    write_pieces(entry, pieces, key=key, digest=digest, settings=settings, seconds=seconds, fit=fit)
    return ConvexPieces(pieces, False, "coacd", digest, key, seconds, fit)


def decompose(vertices: np.ndarray, faces: np.ndarray,
              settings: CoacdSettings) -> list[tuple[np.ndarray, np.ndarray]]:
    """Run CoACD on one closed mesh: list of (vertices, faces) convex pieces."""
    try:
        import coacd
    except ImportError as e:
        raise ImportError("CoACD is needed to split a non-convex object: pip install coacd "
                          "(or the extra: pip install -e '.[physics]')") from e
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(vertices, float), np.asarray(faces, np.int32)),
                            **settings.coacd_arguments())
    return [(np.asarray(v, dtype=float), np.asarray(f, dtype=np.int64)) for v, f in parts]


def piece_fit(vertices: np.ndarray, faces: np.ndarray, pieces: list[tuple[np.ndarray, np.ndarray]],
              *, samples: int = 20000, seed: int = 0) -> dict:
    """How closely convex pieces follow the closed mesh (vertices, faces), m.

    outside_max_m, outside_p99_m: signed distance to the mesh (positive outside) of points
    sampled on the pieces' surfaces (area-weighted, `samples` in all) and their vertices: how far
    the pieces stand off the true surface (a finger resting there is held that far out).
    uncovered_max_m, uncovered_p99_m: distance outside every piece of points sampled on the
    mesh: how deep a finger could sink into the true surface without touching a piece.
    """
    import igl
    import trimesh

    rng = np.random.default_rng(seed)
    meshes = [trimesh.convex.convex_hull(v) for v, _ in pieces]  # as MuJoCo sees them, outward-wound
    areas = np.array([m.area for m in meshes])
    counts = rng.multinomial(samples, areas / areas.sum())
    points = [np.asarray(trimesh.sample.sample_surface(m, int(n), seed=int(rng.integers(1 << 31)))[0])
              for m, n in zip(meshes, counts) if n] + [v for v, _ in pieces]
    points = np.concatenate(points)
    outside = igl.signed_distance(points, np.asarray(vertices, float), np.asarray(faces, np.int64))[0]
    surface = np.asarray(trimesh.sample.sample_surface(trimesh.Trimesh(vertices, faces, process=False),
                                                        samples, seed=seed)[0])
    inside_any = np.full(len(surface), np.inf)
    for hull in meshes:
        inside_any = np.minimum(inside_any, igl.signed_distance(surface, np.asarray(hull.vertices, float),
                                                                np.asarray(hull.faces, np.int64))[0])
    uncovered = np.maximum(inside_any, 0.0)
    return {"outside_max_m": float(outside.max()), "outside_p99_m": float(np.quantile(outside, 0.99)),
            "uncovered_max_m": float(uncovered.max()), "uncovered_p99_m": float(np.quantile(uncovered, 0.99))}


def _rounded(pieces: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Vertices rounded to float32 (as stored: the cache and a sidecar give the same bits)."""
    return [(np.asarray(v, dtype=np.float32).astype(float), f) for v, f in pieces]


def write_pieces(path: Path, pieces: list[tuple[np.ndarray, np.ndarray]], *, key: str, digest: str,
                 settings: CoacdSettings, seconds: float, fit: dict | None = None) -> None:
    """Store pieces as one .npz with the key they answer, how long CoACD took and their fit.

    All vertices (float32: 1e-8 m at these sizes, half the bytes of a committed file) and faces
    concatenated, with per-piece counts.
    """
    vertex_counts = np.array([len(v) for v, _ in pieces], dtype=np.int64)
    face_counts = np.array([len(f) for _, f in pieces], dtype=np.int64)
    cache.save_npz_atomic(
        Path(path),
        key=np.array(key), digest=np.array(digest),
        parameters=np.array(repr(sorted(settings.coacd_arguments().items()))),
        coacd_version=np.array(_coacd_version()), seconds=np.array(seconds),
        fit=np.array(json.dumps(fit or {})),
        vertex_counts=vertex_counts, face_counts=face_counts,
        vertices=np.concatenate([v for v, _ in pieces] + [np.zeros((0, 3))]).astype(np.float32),
        faces=np.concatenate([f for _, f in pieces] + [np.zeros((0, 3), np.int64)]).astype(np.int32),
    )


def _read_pieces(path: Path, key: str):
    """(pieces, CoACD seconds, fit) stored at path when its key matches, else None."""
    arrays = cache.try_load_npz(Path(path))
    if arrays is None:
        return None
    try:
        if str(arrays["key"]) != key:
            logger.debug("%s holds pieces for another key; ignored", path)
            return None
        vertex_ends = np.cumsum(arrays["vertex_counts"])
        face_ends = np.cumsum(arrays["face_counts"])
        vertices = np.split(np.asarray(arrays["vertices"], dtype=np.float32).astype(float), vertex_ends[:-1])
        faces = np.split(np.asarray(arrays["faces"], dtype=np.int64), face_ends[:-1])
        fit = json.loads(str(arrays["fit"])) if "fit" in arrays else {}
        return list(zip(vertices, faces)), float(arrays["seconds"]), fit
    except (KeyError, ValueError) as e:
        logger.warning("convex pieces file %s unusable (%s); ignored", path, e)
        return None


def _coacd_version() -> str:
    try:
        return importlib.metadata.version("coacd")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"
