"""How deep each contact link is in the object, measured where the object's cloud cannot see.

The success test's cloud points are cloud_res apart; an edge or a corner of a link can go
0.8 mm into a flat face between them. This measures the two directions on the meshes
themselves, exactly (libigl's signed distance, negative inside, the sign from the closed
mesh's pseudonormals):

* object in link: the object's surface on a barycentric lattice at most half the cloud
  spacing (and 0.5 mm) apart, the samples the link's SDF puts within its error band of the
  link measured against the link's mesh;
* link in object: each link mesh's vertices and points along its sharp edges
  (geometry.mesh_features, a quarter of the lattice spacing apart) measured against the
  object's mesh.

Depths are m, >= 0, one per contact link.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from sipcc_drake.geometry.mesh_features import feature_points, surface_lattice
from sipcc_drake.geometry.mesh_io import load_mesh_arrays

logger = logging.getLogger(__name__)

#: the object lattice's spacing is at most this fraction of the cloud spacing ...
_LATTICE_FRACTION = 0.5
#: ... and at most this (m): half the checker's 1 mm
_LATTICE_MAX_SPACING = 5e-4
#: link edges are sampled at this fraction of the lattice spacing: where an edge crosses a sharp
#: edge of the object (the bowl's rim) its depth has a kink, and coarser samples miss its top
_FEATURE_FRACTION = 0.25
#: a link feature further than this (m, or the cloud spacing if more) in front of its nearest cloud
#: point, along that point's outward normal, is outside the object and not measured exactly
_OUTSIDE_MARGIN = 1e-3


def _signed_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N,) exact signed distance (m, negative inside) of points (N, 3) to a closed mesh, same frame."""
    if not len(points):
        return np.zeros(0)
    import igl  # imports scipy.sparse: only when measured

    sign = igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
    return np.asarray(igl.signed_distance(np.ascontiguousarray(points, dtype=np.float64), vertices, faces,
                                          sign_type=sign)[0], dtype=float)


class SurfacePenetration:
    """Both directions of a setup's link-object penetration, at any q (meshes read on first use)."""

    def __init__(self, setup) -> None:
        self.setup = setup
        self.spacing = min(_LATTICE_FRACTION * setup.cloud_W.cloud_res, _LATTICE_MAX_SPACING)
        self.band = setup.settings.success.sdf_error_factor * setup.settings.discretization.sdf_res
        self._loaded = False

    def _load(self) -> None:
        """Read the object's and the links' meshes and sample them (once)."""
        if self._loaded:
            return
        setup = self.setup
        scene = setup.scene
        vertices, faces = load_mesh_arrays(scene.object.mesh_path, cache_dir=setup.cache_dir)
        self.object_vertices_O = np.ascontiguousarray(vertices, dtype=np.float64)
        self.object_faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.object_lower_O = vertices.min(axis=0)
        self.object_upper_O = vertices.max(axis=0)
        X_WO = scene.X_WO.GetAsMatrix4()
        self.R_WO, self.p_WO = X_WO[:3, :3], X_WO[:3, 3]
        # the object's triangles in W and their boxes; each one's lattice is made when a link
        # first comes near it (a big box face holds 10^5 samples, most never near a link)
        self._triangles_W = (vertices @ self.R_WO.T + self.p_WO)[faces]
        self._triangle_lower = self._triangles_W.min(axis=1)
        self._triangle_upper = self._triangles_W.max(axis=1)
        self._lattices: dict[int, np.ndarray] = {}
        # the cloud with its outward normals tells features well outside the object from the rest
        self._cloud_tree = cKDTree(setup.cloud_W.points)
        self._outside_margin = max(setup.cloud_W.cloud_res, _OUTSIDE_MARGIN)
        meshes: dict[Path, tuple] = {}
        self.link_meshes = []
        for path in setup.link_meshes:
            key = Path(path)
            if key not in meshes:
                v, f = load_mesh_arrays(key, cache_dir=setup.cache_dir)
                v = np.ascontiguousarray(v, dtype=np.float64)
                f = np.ascontiguousarray(f, dtype=np.int64)
                meshes[key] = (v, f, feature_points(v, f, _FEATURE_FRACTION * self.spacing), v.min(axis=0),
                               v.max(axis=0))
            self.link_meshes.append(meshes[key])
        logger.debug("surface penetration: object lattice at %.2g m, %d link features", self.spacing,
                     sum(len(m[2]) for m in self.link_meshes))
        self._loaded = True

    def _lattice_in_box(self, lower_W: np.ndarray, upper_W: np.ndarray) -> np.ndarray:
        """(M, 3) the object's lattice samples (W) of the triangles whose boxes meet [lower_W, upper_W]."""
        near = np.flatnonzero(np.all((self._triangle_upper >= lower_W) & (self._triangle_lower <= upper_W),
                                     axis=1))
        if not near.size:
            return np.zeros((0, 3))
        one = np.array([[0, 1, 2]])
        for t in near.tolist():
            if t not in self._lattices:
                self._lattices[t] = surface_lattice(self._triangles_W[t], one, self.spacing)
        return np.concatenate([self._lattices[t] for t in near.tolist()], axis=0)

    def object_in_links(self, q: np.ndarray, links: np.ndarray) -> np.ndarray:
        """(L,) per contact link, the deepest object lattice sample inside it (m, >= 0); only links
        are measured, the others get 0."""
        self._load()
        kinematics = self.setup.distance.kinematics
        kinematics.set_q(q)
        out = np.zeros(self.setup.num_links)
        for link in np.asarray(links, dtype=int).tolist():
            vertices, faces, _, lower, upper = self.link_meshes[link]
            corners_G = np.array(np.meshgrid(*zip(lower, upper))).reshape(3, -1).T
            corners_W = corners_G @ kinematics.R_WG[link].T + kinematics.p_WG[link]
            samples_W = self._lattice_in_box(corners_W.min(axis=0) - self.band,
                                             corners_W.max(axis=0) + self.band)
            if not len(samples_W):
                continue
            p_G = kinematics.to_G(link, samples_W)
            in_box = np.all((p_G >= lower - self.band) & (p_G <= upper + self.band), axis=1)
            p_G = p_G[in_box]
            if not len(p_G):
                continue
            near = self.setup.sdfs[link].distance(p_G) <= self.band
            d = _signed_distance(p_G[near], vertices, faces)
            if d.size:
                out[link] = max(0.0, -float(d.min()))
        return out

    def links_in_object(self, q: np.ndarray, links: np.ndarray) -> np.ndarray:
        """(L,) per contact link, the deepest of its vertices and sharp-edge points inside the object
        (m, >= 0); only links are measured, the others get 0."""
        self._load()
        kinematics = self.setup.distance.kinematics
        kinematics.set_q(q)
        out = np.zeros(self.setup.num_links)
        points, owners = [], []
        for link in np.asarray(links, dtype=int).tolist():
            features_G = self.link_meshes[link][2]
            p_W = features_G @ kinematics.R_WG[link].T + kinematics.p_WG[link]
            p_O = (p_W - self.p_WO) @ self.R_WO
            inside_box = np.all((p_O >= self.object_lower_O) & (p_O <= self.object_upper_O), axis=1)
            p_W, p_O = p_W[inside_box], p_O[inside_box]
            # in front of the nearest cloud point by more than the margin: outside, not measured
            _, nearest = self._cloud_tree.query(p_W)
            cloud = self.setup.cloud_W
            height = np.einsum("ij,ij->i", p_W - cloud.points[nearest], cloud.normals[nearest])
            keep = height < self._outside_margin
            points.append(p_O[keep])
            owners.append(np.full(int(keep.sum()), link))
        if points:  # one query: libigl builds the object's tree at every call
            d = _signed_distance(np.concatenate(points), self.object_vertices_O, self.object_faces)
            np.maximum.at(out, np.concatenate(owners).astype(np.int64), np.maximum(-d, 0.0))
        return out
