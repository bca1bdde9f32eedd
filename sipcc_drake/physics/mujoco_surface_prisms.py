"""Convex pieces that follow a closed mesh's surface exactly: one thin prism under each triangle.

CoACD's pieces of the 3 mm walls of the bowl and the wine glass stand up to 2.5-2.7 mm proud of
the surface (coacd_pieces.py measures it), which is as large as the gaps the hold check is meant
to judge. This is the alternative for thin-walled (or any) closed meshes: for each triangle, the
convex hull of its three vertices and the same three moved inward along their vertex normals by
a depth h. The outer face of each prism is the triangle itself, so the union of the prisms has
the mesh's surface exactly (nothing proud, nothing uncovered), and the prisms stay inside the
solid: h is `fraction` of the local wall thickness (measured along the inward normal with
libigl's exact signed distance), at most `max_depth_m`. Inside the solid, beyond h, the union is
hollow, which a contact that sinks less than h never sees.

The price is one MuJoCo geom per triangle (15,104 for the bowl, 18,176 for the wine glass):
a simulated second costs about ten times a CoACD model's. Pieces are cached in the geometry
cache (keyed on the mesh digest and the parameters); making them takes a few seconds.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sipcc_drake.geometry import cache
from sipcc_drake.geometry.mesh_io import load_mesh, mesh_digest
from sipcc_drake.physics.coacd_pieces import ConvexPieces, volume_hull_ratio
from sipcc_drake.validation import check_fields

logger = logging.getLogger(__name__)

#: Bump when the construction changes.
PRISMS_VERSION = 1

#: The 8 triangles of a prism over vertices 0-2 (outer, counter-clockwise seen from outside) and
#: 3-5 (inner, below 0-2): MuJoCo takes the hull of the vertices anyway; these only close it.
PRISM_FACES = np.array([[0, 1, 2], [3, 5, 4], [0, 3, 1], [1, 3, 4], [1, 4, 2], [2, 4, 5], [2, 5, 0],
                        [0, 5, 3]], dtype=np.int64)


@dataclass(frozen=True)
class SurfacePrismSettings:
    """How deep the prisms reach into the solid (SI units).

    fraction: depth h as a fraction of the local wall thickness (0.8: a 3 mm wall gets 2.4 mm
        prisms, whose inner faces stay 0.6 mm clear of the wall's other side).
    max_depth_m: h at most this, m (5 mm: a solid part gets a 5 mm skin).
    min_depth_m: h at least this, m (0.2 mm: a knife edge still gets a solid prism).
    probe_step_m, probe_reach_m: the thickness under a triangle is found by sampling the signed
        distance along its inward normal every probe_step_m up to probe_reach_m, m (0.25 mm: a
        3 mm wall is measured to 8 %, inside the 20 % that fraction leaves).
    max_triangles: a mesh with more triangles is refused (ValueError): MuJoCo would carry one
        geom per triangle.
    convex_volume_ratio: a mesh at least this convex (volume / hull volume) is its own single
        piece, as in coacd_pieces.
    """

    fraction: float = 0.8
    max_depth_m: float = 0.005
    min_depth_m: float = 2e-4
    probe_step_m: float = 2.5e-4
    probe_reach_m: float = 0.01
    max_triangles: int = 60_000
    convex_volume_ratio: float = 0.999

    def __post_init__(self) -> None:
        check_fields(self, at_least_one=("max_triangles",), fractions=("convex_volume_ratio",),
                     positive=("fraction", "max_depth_m", "min_depth_m", "probe_step_m", "probe_reach_m"))


def surface_prisms(mesh_path: str | Path, settings: SurfacePrismSettings | None = None, *,
                   cache_dir: str | Path | None = None) -> ConvexPieces:
    """The mesh at mesh_path as one prism per triangle (module docstring), or itself when convex."""
    settings = settings or SurfacePrismSettings()
    mesh = load_mesh(mesh_path, cache_dir=cache_dir)
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    digest = mesh_digest(mesh)
    key = cache.cache_key("surface_prisms", PRISMS_VERSION, digest, sorted(asdict(settings).items()))
    if volume_hull_ratio(vertices, faces) >= settings.convex_volume_ratio:
        return ConvexPieces([(vertices, faces)], True, "convex", digest, key, 0.0)
    if len(faces) > settings.max_triangles:
        raise ValueError(f"{mesh_path}: {len(faces)} triangles, more than max_triangles "
                         f"({settings.max_triangles}) prisms; simplify the mesh or use CoACD pieces")
    entry = cache.resolve_cache_dir(cache_dir) / "surface_prisms" / f"{key}.npz"
    arrays = cache.try_load_npz(entry)
    if arrays is not None and str(arrays.get("key", "")) == key:
        prisms = np.asarray(arrays["prisms"], dtype=float)
        seconds = float(arrays["seconds"])
        source = "cache"
    else:
        start = time.perf_counter()
        prisms = build_prisms(vertices, faces, np.asarray(mesh.vertex_normals, dtype=float),
                              np.asarray(mesh.face_normals, dtype=float), settings)
        seconds = time.perf_counter() - start
        cache.save_npz_atomic(entry, key=np.array(key), prisms=prisms, seconds=np.array(seconds))
        source = "built"
        logger.info("%s: %d surface prisms in %.1f s", mesh_path, len(prisms), seconds)
    pieces = [(p, PRISM_FACES) for p in prisms]
    fit = {"outside_max_m": 0.0, "uncovered_max_m": 0.0, "min_depth_m": float(_depths(prisms).min()),
           "median_depth_m": float(np.median(_depths(prisms)))}
    return ConvexPieces(pieces, False, f"prisms ({source})", digest, key, seconds, fit)


def build_prisms(vertices: np.ndarray, faces: np.ndarray, vertex_normals: np.ndarray,
                 face_normals: np.ndarray, settings: SurfacePrismSettings) -> np.ndarray:
    """(F, 6, 3) prisms: rows 0-2 a triangle's vertices, rows 3-5 the same moved inward by h.

    h per vertex: settings.fraction of the thinnest wall under the triangles around it (clipped to
    [min_depth_m, max_depth_m]); then halved (up to 4 times) where the inner point would not be
    inside the solid by 5 % of h.
    """
    import igl

    thickness = wall_thickness(vertices, faces, face_normals, settings)
    per_vertex = np.full(len(vertices), np.inf)
    np.minimum.at(per_vertex, faces.ravel(), np.repeat(thickness, 3))
    depth = np.clip(settings.fraction * per_vertex, settings.min_depth_m, settings.max_depth_m)
    inner = vertices - depth[:, None] * vertex_normals
    for _ in range(4):  # a vertex normal at a sharp edge can point out of the solid: pull it back
        signed = igl.signed_distance(inner, vertices, faces)[0]
        bad = signed > -0.05 * depth  # not inside by at least 5 % of its depth
        if not bad.any():
            break
        depth[bad] *= 0.5
        inner[bad] = vertices[bad] - depth[bad, None] * vertex_normals[bad]
    return np.concatenate([vertices[faces], inner[faces]], axis=1)


def wall_thickness(vertices: np.ndarray, faces: np.ndarray, face_normals: np.ndarray,
                   settings: SurfacePrismSettings) -> np.ndarray:
    """(F,) wall thickness under each triangle, m.

    The distance along the triangle's inward normal, from its centroid, to where the segment leaves
    the solid again (probe_reach_m when it does not within reach).
    """
    import igl

    centroids = vertices[faces].mean(axis=1)
    steps = np.arange(settings.probe_step_m, settings.probe_reach_m + 1e-12, settings.probe_step_m)
    probes = centroids[:, None, :] - steps[None, :, None] * face_normals[:, None, :]
    signed = igl.signed_distance(probes.reshape(-1, 3), vertices, faces)[0].reshape(len(faces), len(steps))
    outside = signed > 0.0
    first = np.where(outside.any(axis=1), outside.argmax(axis=1), len(steps) - 1)
    return steps[first]


def _depths(prisms: np.ndarray) -> np.ndarray:
    return np.linalg.norm(prisms[:, :3] - prisms[:, 3:], axis=2).ravel()
