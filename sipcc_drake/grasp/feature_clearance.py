"""The links' corners and sharp edges kept out of the object, as constraints of the MPCC on x.

The MPCC keeps the object's cloud points out of the links; a box-shaped link can still press
an edge or a corner into a flat face between cloud points (Allegro's tessellated primitives on
the box, 0.8 mm deep). Here each contact link's features (its vertices and points along its
sharp edges, geometry.mesh_features, at the cloud spacing) are kept out of the object: one
smooth row per link,

    c_l(q) = sum_k max(-d(p_k(q)), 0)^2 / max_depth  <=  max_depth,

d the object's signed distance (negative inside) from an SDF grid of its mesh, built once and
cached like the links' (in the setup's cache folder, the run's --cache-dir). So a single feature
max_depth deep meets the bound, and a link with no feature inside the object has a zero row and
a zero gradient. With object_features, the
same row also sums the object's own features (a box's corners and edges, fixed in W) inside the
link, by the link's SDF. In the manner of Drake's MinimumDistanceLowerBoundConstraint, but with the penalty
starting at the surface: a link face resting on the object adds nothing.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from sipcc_drake.geometry.mesh_features import feature_points
from sipcc_drake.geometry.mesh_io import load_mesh_arrays
from sipcc_drake.geometry.sdf import load_signed_distance_field
from sipcc_drake.grasp.settings import FeatureClearanceSettings
from sipcc_drake.sipcc.mpcc.autodiff import pack_values, split_seed

logger = logging.getLogger(__name__)

#: link features are sampled along edges at most this far apart (m), and at most cloud_res
_MAX_FEATURE_SPACING = 1e-3


class FeatureClearance:
    """c(q) (L,) and dc/dq (L, nq) of a setup's contact links (see the module docstring).

    setup: a GraspSetup; link_columns: (L, nq) bool, the entries of q that move each link.
    """

    def __init__(self, setup, settings: FeatureClearanceSettings, link_columns: np.ndarray) -> None:
        self.setup = setup
        self.settings = settings
        self.link_columns = np.asarray(link_columns, dtype=bool)
        scene = setup.scene
        self.field = load_signed_distance_field(Path(scene.object.mesh_path), settings.object_sdf_res,
                                                cache_dir=setup.cache_dir)
        X_WO = scene.X_WO.GetAsMatrix4()
        self.R_WO, self.p_WO = X_WO[:3, :3].copy(), X_WO[:3, 3].copy()
        spacing = min(setup.cloud_W.cloud_res, _MAX_FEATURE_SPACING)
        features: dict[Path, np.ndarray] = {}
        per_link = []
        for path in setup.link_meshes:
            key = Path(path)
            if key not in features:
                vertices, faces = load_mesh_arrays(key, cache_dir=setup.cache_dir)
                features[key] = feature_points(vertices, faces, spacing, settings.sharp_angle_deg)
            per_link.append(features[key])
        #: (K, 3) every link's features in its G frame, and (K,) the link each belongs to
        self.features_G = np.concatenate(per_link, axis=0)
        self.owner = np.concatenate([np.full(len(f), i) for i, f in enumerate(per_link)]).astype(np.int64)
        self._lower_O = self.field.mesh_lower
        self._upper_O = self.field.mesh_upper
        # the other way: the object's own corners and sharp edges (a box's), fixed in W, against
        # each link's SDF
        vertices, faces = load_mesh_arrays(Path(scene.object.mesh_path), cache_dir=setup.cache_dir)
        self.object_features_W = (feature_points(vertices, faces, spacing, settings.sharp_angle_deg)
                                  @ self.R_WO.T + self.p_WO)
        self._box_centre_G = np.array([0.5 * (f.mesh_lower + f.mesh_upper) for f in setup.sdfs])
        self._box_half_G = np.array([0.5 * (f.mesh_upper - f.mesh_lower) for f in setup.sdfs])
        self._memo: tuple[bytes, np.ndarray, np.ndarray] | None = None
        logger.debug("feature clearance: %d features on %d links at %.2g m", len(self.owner), len(per_link),
                     spacing)

    @property
    def num_rows(self) -> int:
        """One row per contact link."""
        return self.setup.num_links

    def depths(self, q: np.ndarray) -> np.ndarray:
        """(L,) per link at q, the deepest of its features inside the object and (object_features)
        of the object's features inside it (m, >= 0; the SDFs' figures)."""
        inside, d, _, _ = self._inside(q)
        out = np.zeros(self.num_rows)
        np.maximum.at(out, self.owner[inside], np.maximum(-d, 0.0))
        if self.settings.object_features:
            links, d, _, _ = self._object_features_inside(q)
            np.maximum.at(out, links, np.maximum(-d, 0.0))
        return out

    def _inside(self, q: np.ndarray):
        """The features inside the object at q: their indices, SDF values (<0), gradients in W and
        world positions."""
        kinematics = self.setup.distance.kinematics
        kinematics.set_q(q)
        owner = self.owner
        p_W = np.einsum("kij,kj->ki", kinematics.R_WG[owner], self.features_G) + kinematics.p_WG[owner]
        p_O = (p_W - self.p_WO) @ self.R_WO
        candidates = np.flatnonzero(np.all((p_O >= self._lower_O) & (p_O <= self._upper_O), axis=1))
        if not candidates.size:
            return candidates, np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        d, grad_O = self.field.distance_and_gradient(p_O[candidates])
        keep = d < 0.0
        grad_W = np.asarray(grad_O)[keep] @ self.R_WO.T
        return candidates[keep], d[keep], grad_W, p_W[candidates[keep]]

    def values_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """c(q) (L,) m and dc/dq (L, nq); the last q's kept (SNOPT asks again for the gradient)."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1].copy(), self._memo[2].copy()
        bound = self.settings.max_depth
        index, d, grad_W, p_W = self._inside(q)
        values = np.zeros(self.num_rows)
        J = np.zeros((self.num_rows, q.size))
        if index.size:
            links = self.owner[index]
            np.add.at(values, links, d * d / bound)
            kinematics = self.setup.distance.kinematics
            bodies = kinematics.link_body[links]
            J_body = kinematics.body_jacobians(np.unique(bodies).tolist())  # (B, 6, nq): [J_w; J_v]
            arm = p_W - kinematics.p_WB[links]
            weight = (2.0 * d / bound)[:, None]  # d(d^2/bound)/dd, times grad d
            dv = weight * grad_W  # (M, 3), against the body origin's velocity
            dw = weight * np.cross(arm, grad_W)  # (M, 3), against its angular velocity
            rows = (np.einsum("mi,min->mn", dv, J_body[bodies, 3:])
                    + np.einsum("mi,min->mn", dw, J_body[bodies, :3]))
            np.add.at(J, links, rows)
        # the object's features inside the links: the link moves, the point stays (hence the sign)
        links, d, grad_W, p_W = self._object_features_inside(q) if self.settings.object_features else (
            np.zeros(0, dtype=np.int64), None, None, None)
        if links.size:
            np.add.at(values, links, d * d / bound)
            kinematics = self.setup.distance.kinematics
            bodies = kinematics.link_body[links]
            J_body = kinematics.body_jacobians(np.unique(bodies).tolist())
            arm = p_W - kinematics.p_WB[links]
            weight = (-2.0 * d / bound)[:, None]
            dv, dw = weight * grad_W, weight * np.cross(arm, grad_W)
            rows = (np.einsum("mi,min->mn", dv, J_body[bodies, 3:])
                    + np.einsum("mi,min->mn", dw, J_body[bodies, :3]))
            np.add.at(J, links, rows)
        self._memo = (key, values, J)
        return values.copy(), J.copy()

    def _object_features_inside(self, q: np.ndarray):
        """The object's features inside a link at q: (links (M,), link SDF values < 0 (M,), their
        gradients in W (M, 3), the points in W (M, 3))."""
        kinematics = self.setup.distance.kinematics
        kinematics.set_q(q)
        links_out, d_out, grad_out, p_out = [], [], [], []
        points = self.object_features_W
        for link in range(self.num_rows):
            p_G = kinematics.to_G(link, points)
            in_box = np.abs(p_G - self._box_centre_G[link]) <= self._box_half_G[link]
            near = np.flatnonzero(np.all(in_box, axis=1))
            if not near.size:
                continue
            d, grad_G = self.setup.sdfs[link].distance_and_gradient(p_G[near])
            keep = d < 0.0
            if not keep.any():
                continue
            links_out.append(np.full(int(keep.sum()), link))
            d_out.append(d[keep])
            grad_out.append(np.asarray(grad_G)[keep] @ kinematics.R_WG[link].T)
            p_out.append(points[near[keep]])
        if not links_out:
            return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        return (np.concatenate(links_out).astype(np.int64), np.concatenate(d_out), np.concatenate(grad_out),
                np.concatenate(p_out))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The rows at x (floats, or AutoDiffXd carrying the Jacobian): a Drake constraint function."""
        values, seed = split_seed(x)
        c, J = self.values_and_jacobian(values)
        return pack_values(c, J, seed)

    def add_to(self, prog, x_vars: np.ndarray):
        """Bind the rows c(x) <= max_depth on x_vars to prog, with their sparsity; the binding."""
        n = self.num_rows
        binding = prog.AddConstraint(self, np.full(n, -np.inf), np.full(n, self.settings.max_depth), x_vars,
                                     "feature_clearance")
        rows, cols = np.nonzero(self.link_columns)
        binding.evaluator().SetGradientSparsityPattern(list(zip(rows.tolist(), cols.tolist())))
        return binding
