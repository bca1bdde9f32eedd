"""World poses of robot links' geometry frames, and their bodies' Jacobians, at one q at a time.

Each link l is a geometry frame G_l rigidly attached to body B_l at X_BG (several links may share
a body). set_q evaluates the plant once per new q; the spatial Jacobians of the distinct bodies'
origins are computed lazily, once per q and body. q is the plant's full position vector (nq,).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable

from sipcc_drake.errors import InputError


class LinkKinematics:
    """Poses X_WG (R_WG (L, 3, 3), p_WG (L, 3)) and X_WB of the links at the last q set.

    plant: a finalized float MultibodyPlant (this object keeps its own context).
    links: [(body, X_BG)], the geometry pose G in body B (RigidTransform or a 4 x 4 matrix).
    """

    def __init__(self, plant: MultibodyPlant, links: Sequence[tuple[object, RigidTransform]]) -> None:
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.bodies = [body for body, _ in links]
        self.X_BG = [
            X if isinstance(X, RigidTransform) else RigidTransform(np.asarray(X, float))
            for _, X in links
        ]
        self.nq = plant.num_positions()
        self._world = plant.world_frame()
        #: the configuration of the poses below (None before the first set_q)
        self.q: np.ndarray | None = None
        # distinct bodies (several links may share one) and each link's body among them
        body_ids: dict[int, int] = {}
        for body in self.bodies:
            body_ids.setdefault(int(body.index()), len(body_ids))
        #: (L,) each link's distinct-body index
        self.link_body = np.array([body_ids[int(b.index())] for b in self.bodies], dtype=np.int64)
        self._body_index = list(body_ids)  # distinct body -> plant BodyIndex (int)
        self._body_frames = [plant.get_body(BodyIndex(i)).body_frame() for i in self._body_index]
        # links whose G is not their body frame: X_WG = X_WB X_BG through Drake (numpy's
        # product rounds the translation differently, and values should not depend on the path)
        self._posed_links = [
            i for i, X in enumerate(self.X_BG) if not np.array_equal(X.GetAsMatrix4(), np.eye(4))
        ]
        n_links = len(links)
        self.R_WG = np.zeros((n_links, 3, 3))
        self.p_WG = np.zeros((n_links, 3))
        self.R_WB = np.zeros((n_links, 3, 3))
        self.p_WB = np.zeros((n_links, 3))
        # per distinct body at self.q: [J_w; J_v] of the body origin (kQDot, world), filled lazily
        self._J_body = np.zeros((len(self._body_index), 6, self.nq))
        self._J_valid = np.zeros(len(self._body_index), dtype=bool)
        self._origin_G = np.zeros(3)
        self._body_poses_port = plant.get_body_poses_output_port()

    def set_q(self, q: np.ndarray) -> None:
        """Pose every link at q (nq,); nothing is recomputed when q is the last q set."""
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.size != self.nq:
            raise InputError(f"q has {q.size} entries; the plant has nq = {self.nq}")
        if self.q is not None and np.array_equal(q, self.q):
            return
        self.plant.SetPositions(self.context, q)
        poses = self._body_poses_port.Eval(self.context)
        X_WB = np.array([poses[b].GetAsMatrix34() for b in self._body_index])[self.link_body]
        self.R_WB[:] = X_WB[:, :, :3]
        self.p_WB[:] = X_WB[:, :, 3]
        self.R_WG[:] = self.R_WB
        self.p_WG[:] = self.p_WB
        for i in self._posed_links:
            X_WG = poses[self._body_index[self.link_body[i]]].multiply(self.X_BG[i]).GetAsMatrix34()
            self.R_WG[i] = X_WG[:, :3]
            self.p_WG[i] = X_WG[:, 3]
        self._J_valid[:] = False
        self.q = q.copy()

    def body_jacobians(self, bodies: list[int]) -> np.ndarray:
        """(B, 6, nq) [J_w; J_v] (kQDot, in world) of the distinct bodies' origins at self.q,
        computed once per q and body (SNOPT evaluates one q for several constraints).
        bodies: the distinct-body indices needed (no repeats); the other rows are stale."""
        valid = self._J_valid
        for b in bodies:
            if not valid[b]:
                self._J_body[b] = self.plant.CalcJacobianSpatialVelocity(
                    self.context, JacobianWrtVariable.kQDot, self._body_frames[b], self._origin_G,
                    self._world, self._world,
                )  # rows 0-2 angular, 3-5 translational
                valid[b] = True
        return self._J_body

    def pose_of_link(self, q: np.ndarray, link: int) -> RigidTransform:
        """X_WG of link's geometry frame at configuration q."""
        self.set_q(q)
        return RigidTransform(RotationMatrix(self.R_WG[link].copy()), self.p_WG[link].copy())

    def to_G(self, link: int, p_W: np.ndarray) -> np.ndarray:
        """(M, 3) p_G of world points p_W (M, 3) in one link's frame at self.q (a 2-D product)."""
        return (p_W - self.p_WG[link]) @ self.R_WG[link]

    def pairs_to_G(self, link_index: np.ndarray, p_W: np.ndarray, R_WG: np.ndarray) -> np.ndarray:
        """(N, 3) p_G of points p_W (N, 3) in their links' G frames; R_WG (N, 3, 3) gathered.
        A stacked matmul, not to_G's 2-D product through BLAS: the two agree to a few ulps
        (~1e-17 m), and bit for bit only on some CPUs and BLAS kernels."""
        return np.matmul((p_W - self.p_WG.take(link_index, axis=0))[:, None, :], R_WG)[:, 0]

    def link_frames(self, links: np.ndarray, owner: np.ndarray, p_W: np.ndarray) -> np.ndarray:
        """(P, 3) p_G of world points p_W (P, 3) in the frame of links[owner], owner sorted:
        one (M, 3) @ (3, 3) product per link, as to_G (agreeing with it to a few ulps,
        ~1e-17 m: BLAS may round a row otherwise in a batch of another size)."""
        p_G = np.empty_like(p_W)
        bounds = np.searchsorted(owner, np.arange(links.size + 1))
        for k in np.flatnonzero(bounds[1:] > bounds[:-1]):
            a, b = bounds[k], bounds[k + 1]
            link = links[k]
            p_G[a:b] = (p_W[a:b] - self.p_WG[link]) @ self.R_WG[link]
        return p_G
