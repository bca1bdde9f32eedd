"""Signed distances between robot links (SDF grids) and a fixed object point cloud.

This is what the SIPCC solver evaluates: g(q, y) for index points y of the object cloud,
its gradient in q, and each link's deepest cloud point (the maximum-violation oracle).
The object is fixed in world; each link l carries an SDF in its geometry frame G_l,
rigidly attached to body B_l at X_BG. Signed distances are metres, negative inside a link.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable

from sipcc_drake.errors import InputError
from sipcc_drake.geometry._recent import RecentResults
from sipcc_drake.geometry.point_cloud import ObjectPointCloud
from sipcc_drake.geometry.sdf import SignedDistanceField
from sipcc_drake.geometry.sdf_set import QueryConstants, SignedDistanceFieldSet

logger = logging.getLogger(__name__)

#: Slack on box-prefilter comparisons, metres (covers float32 rounding of grid values).
_BOX_SLACK = 1e-6

#: Cells per block edge in the cloud's bucket grid (blocks prune searches of large boxes).
_BLOCK = 4

#: deepest_points results kept for repeated q (a few line-search trials back).
_DEEPEST_MEMO = 8

#: deepest_points tightens its bounds with one point of each candidate cell whose centre is
#: within this many cell half diagonals of the link box's nearest candidate cell (0.5 left
#: 66k SDF evaluations in the bowl close solve's searches, 4: 111k, the exact bounds: 47k).
_TIGHTEN_REACH = 0.5


class _CloudBuckets:
    """The cloud's points bucketed on a regular world grid (CSR over all cells), for
    fetching the points inside an axis-aligned world box without a KD-tree walk."""

    def __init__(self, points: np.ndarray, cell: float) -> None:
        self.cell = float(cell)
        self.lower = points.min(axis=0) - 1e-9
        ijk = np.floor((points - self.lower) / self.cell).astype(np.int64)
        self.dims = ijk.max(axis=0) + 1
        key = (ijk[:, 0] * self.dims[1] + ijk[:, 1]) * self.dims[2] + ijk[:, 2]
        self.order = np.argsort(key, kind="stable")  # sorted position -> cloud index
        n_cells = int(np.prod(self.dims))
        counts = np.bincount(key, minlength=n_cells)
        self.start = np.zeros(n_cells + 1, dtype=np.int64)
        np.cumsum(counts, out=self.start[1:])
        self.points = np.ascontiguousarray(points[self.order])
        # the non-empty cells (ascending ids) with their (i, j, k), grouped in blocks of
        # _BLOCK^3 cells so that a large box is searched block by block
        self._nonempty = np.flatnonzero(counts)
        self._nonempty_ijk = np.column_stack(
            [
                self._nonempty // (self.dims[1] * self.dims[2]),
                (self._nonempty // self.dims[2]) % self.dims[1],
                self._nonempty % self.dims[2],
            ]
        )
        bijk = self._nonempty_ijk // _BLOCK
        bdims = bijk.max(axis=0) + 1
        bkey = (bijk[:, 0] * bdims[1] + bijk[:, 1]) * bdims[2] + bijk[:, 2]
        #: non-empty cells (indices into _nonempty) sorted by block, and each block's range
        self._cells_by_block = np.argsort(bkey, kind="stable")
        blocks, first = np.unique(bkey[self._cells_by_block], return_index=True)
        self._block_start = np.append(first, bkey.size).astype(np.int64)
        block_ijk = np.column_stack(
            [blocks // (bdims[1] * bdims[2]), (blocks // bdims[2]) % bdims[1], blocks % bdims[2]]
        )
        #: (B, 3) world centres of the non-empty blocks; half diagonal of a block, m
        self.block_centres = self.lower + (block_ijk * _BLOCK + 0.5 * _BLOCK) * self.cell
        self.block_half_diagonal = 0.5 * np.sqrt(3.0) * _BLOCK * self.cell
        #: per non-empty cell (in _nonempty order): world centre (C, 3), first position in
        #: self.points and point count (C,)
        self.cell_centres = self.lower + (self._nonempty_ijk + 0.5) * self.cell
        self.cell_start = self.start[self._nonempty]
        self.cell_count = counts[self._nonempty]
        #: (B,) cloud index of one point of each block (the first of its first cell)
        self.block_seed = self.order[self.cell_start[self._cells_by_block[self._block_start[:-1]]]]

    def cells_in_box(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Non-empty cells meeting the world box [lo, hi]: (linear ids (C,), centres (C, 3))."""
        a = np.maximum(np.floor((lo - self.lower) / self.cell).astype(np.int64), 0)
        b = np.minimum(np.floor((hi - self.lower) / self.cell).astype(np.int64), self.dims - 1)
        if np.any(b < a):
            return np.empty(0, dtype=np.int64), np.empty((0, 3))
        ix = np.arange(a[0], b[0] + 1)
        iy = np.arange(a[1], b[1] + 1)
        iz = np.arange(a[2], b[2] + 1)
        ids = ((ix[:, None, None] * self.dims[1] + iy[None, :, None]) * self.dims[2] + iz).reshape(-1)
        ids = ids[self.start[ids + 1] > self.start[ids]]
        ijk = np.empty((ids.size, 3))
        ijk[:, 2] = ids % self.dims[2]
        rest = ids // self.dims[2]
        ijk[:, 1] = rest % self.dims[1]
        ijk[:, 0] = rest // self.dims[1]
        return ids, self.lower + (ijk + 0.5) * self.cell

    def positions_of_cells(self, ids: np.ndarray) -> np.ndarray:
        """Positions (into self.points / self.order) of all points in the given cells."""
        s = self.start[ids]
        return _concatenated_ranges(s, self.start[ids + 1] - s)


def _concatenated_ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """starts[i] .. starts[i] + lengths[i] - 1 for all i, concatenated (all lengths > 0)."""
    total = int(lengths.sum())
    if total == 0:
        return np.empty(0, dtype=np.int64)
    out = np.ones(total, dtype=np.int64)
    out[0] = starts[0]
    ends = np.cumsum(lengths)[:-1]
    out[ends] = starts[1:] - (starts[:-1] + lengths[:-1]) + 1
    return np.cumsum(out)


@dataclass(frozen=True)
class _Pairs:
    """A checked set of (link, cloud point) pairs and what distances needs of it besides q."""

    link_index: np.ndarray  # (N,) int64
    p_W: np.ndarray  # (N, 3) the cloud points, m
    body: np.ndarray  # (N,) each pair's distinct-body index
    bodies: list[int]  # the distinct bodies present
    single_link: bool  # every pair on one link
    sdf_constants: QueryConstants  # field_set.query_constants(link_index)


#: nearest_points answers kept (2000 points each: 32 kB).
_NEAREST_MEMO = 128

#: Pair sets whose checks and gathers distances keeps (the MPCC's, the line search's, ...).
_PAIR_MEMO = 4


class RobotObjectDistance:
    """Signed distances from a world-fixed object cloud to the links of a robot.

    plant: a finalized float MultibodyPlant (this object keeps its own context).
    links: [(body, X_BG)], the collision geometry pose G in body B (RigidTransform).
    sdfs: one SignedDistanceField per link, in its G frame (same order as links).
    cloud_W: the object's point cloud in world.
    q everywhere is the plant's full position vector, (nq,).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        links: Sequence[tuple[object, RigidTransform]],
        sdfs: Sequence[SignedDistanceField],
        cloud_W: ObjectPointCloud,
        *,
        bucket_size: float | None = None,
    ) -> None:
        if not plant.is_finalized():
            raise InputError("RobotObjectDistance: plant must be finalized")
        if len(links) != len(sdfs):
            raise InputError(
                f"RobotObjectDistance: {len(links)} links but {len(sdfs)} sdfs; one SDF per link"
            )
        if len(links) == 0:
            raise InputError("RobotObjectDistance: links is empty")
        if len(cloud_W) == 0:
            raise InputError("RobotObjectDistance: cloud_W has no points")
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.bodies = [body for body, _ in links]
        self.X_BG = [
            X if isinstance(X, RigidTransform) else RigidTransform(np.asarray(X, float))
            for _, X in links
        ]
        self.sdfs = list(sdfs)
        #: all link fields packed for one vectorized query over mixed links.
        self.field_set = SignedDistanceFieldSet(self.sdfs)
        self.cloud_W = cloud_W
        self.nq = plant.num_positions()
        self._world = plant.world_frame()
        if bucket_size is None:
            bucket_size = max(4.0 * cloud_W.spacing, 2e-3)
        self._buckets = _CloudBuckets(cloud_W.points, bucket_size)
        # per-link constants in G: box centre, half extents, bounding radius
        self._box_center_G = np.array([s.center for s in self.sdfs])
        self._box_half_G = np.array([0.5 * (s.mesh_upper - s.mesh_lower) for s in self.sdfs])
        self._radius = np.array([s.radius for s in self.sdfs])
        self._cell_half_diagonal = 0.5 * np.sqrt(3.0) * bucket_size
        self._last_deepest = np.zeros(len(links), dtype=np.int64)
        self._knn_radius: dict[int, float] = {}  # k -> search radius that last sufficed, m
        #: (point, k) -> (indices, squared distances) of the last nearest_points answers
        self._nearest_memo: RecentResults[tuple[np.ndarray, np.ndarray]] = RecentResults(_NEAREST_MEMO)
        self._q: np.ndarray | None = None
        # distinct bodies (several links may share one) and each link's body among them
        body_ids: dict[int, int] = {}
        for body in self.bodies:
            body_ids.setdefault(int(body.index()), len(body_ids))
        self._link_body = np.array([body_ids[int(b.index())] for b in self.bodies], dtype=np.int64)
        self._body_index = list(body_ids)  # distinct body -> plant BodyIndex (int)
        self._body_frames = [plant.get_body(BodyIndex(i)).body_frame() for i in self._body_index]
        # links whose G is not their body frame: X_WG = X_WB X_BG through Drake (numpy's
        # product rounds the translation differently, and values should not depend on the path)
        self._posed_links = [
            i for i, X in enumerate(self.X_BG) if not np.array_equal(X.GetAsMatrix4(), np.eye(4))
        ]
        self._R_WG = np.zeros((len(links), 3, 3))
        self._p_WG = np.zeros((len(links), 3))
        self._R_WB = np.zeros((len(links), 3, 3))
        self._p_WB = np.zeros((len(links), 3))
        # per distinct body at self._q: [J_w; J_v] of the body origin (kQDot, world), filled lazily
        self._J_body = np.zeros((len(self._body_index), 6, self.nq))
        self._J_valid = np.zeros(len(self._body_index), dtype=bool)
        #: q bytes -> (indices, distances) of the last _DEEPEST_MEMO deepest_points calls: the
        #: line search asks again at the full step for its violating points after evaluating
        #: other trials (up to 3 calls later in the bowl close solve)
        self._deepest_memo: RecentResults[tuple[np.ndarray, np.ndarray]] = RecentResults(_DEEPEST_MEMO)
        self._origin_G = np.zeros(3)
        self._body_poses_port = plant.get_body_poses_output_port()
        #: (link bytes, point bytes) -> _Pairs of the last _PAIR_MEMO pair sets
        self._pair_memo: RecentResults[_Pairs] = RecentResults(_PAIR_MEMO)

    @property
    def num_links(self) -> int:
        """Number of links L."""
        return len(self.sdfs)

    # ------------------------------------------------------------------ kinematics
    def _set_q(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.size != self.nq:
            raise InputError(f"q has {q.size} entries; the plant has nq = {self.nq}")
        if self._q is not None and np.array_equal(q, self._q):
            return
        self.plant.SetPositions(self.context, q)
        poses = self._body_poses_port.Eval(self.context)
        X_WB = np.array([poses[b].GetAsMatrix34() for b in self._body_index])[self._link_body]
        self._R_WB[:] = X_WB[:, :, :3]
        self._p_WB[:] = X_WB[:, :, 3]
        self._R_WG[:] = self._R_WB
        self._p_WG[:] = self._p_WB
        for i in self._posed_links:
            X_WG = poses[self._body_index[self._link_body[i]]].multiply(self.X_BG[i]).GetAsMatrix34()
            self._R_WG[i] = X_WG[:, :3]
            self._p_WG[i] = X_WG[:, 3]
        self._J_valid[:] = False
        self._q = q.copy()

    def _body_jacobians(self, bodies: list[int]) -> np.ndarray:
        """(B, 6, nq) [J_w; J_v] (kQDot, in world) of the distinct bodies' origins at self._q,
        computed once per q and body (SNOPT evaluates one q for several constraints).
        bodies: the distinct-body indices needed (no repeats)."""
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
        self._set_q(q)
        return RigidTransform(RotationMatrix(self._R_WG[link].copy()), self._p_WG[link].copy())

    def _to_G(self, link: int, p_W: np.ndarray) -> np.ndarray:
        return (p_W - self._p_WG[link]) @ self._R_WG[link]

    # ------------------------------------------------------------------ distances
    def distances(
        self, q: np.ndarray, link_index: np.ndarray, point_index: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance of each cloud point to its link, and its gradient in q.

        link_index, point_index: (N,) int. Returns d (N,) metres (negative = point inside
        the link) and d_dq (N, nq) = -n_W^T J_q with n_W the SDF gradient in world and
        J_q the kQDot translational Jacobian of the body-fixed point coincident with y.
        All pairs go through one packed-SDF evaluation; J_q(P) = J_v(Bo) - [p_BoP]x J_w
        from one spatial Jacobian per body and q.
        """
        pairs = self._pairs(link_index, point_index)
        self._set_q(q)
        link_index, p_W = pairs.link_index, pairs.p_W
        R_WG = self._R_WG.take(link_index, axis=0)
        p_G = self._pairs_to_G(link_index, p_W, R_WG)
        d, g_G = self.field_set.distance_and_gradient(link_index, p_G, constants=pairs.sdf_constants)
        n_W = np.matmul(g_G[:, None, :], R_WG.transpose(0, 2, 1))[:, 0]  # R_WG g_G
        J = self._body_jacobians(pairs.bodies)
        # -n.(v_Bo + w x r) = (n x r).w - n.v_Bo, r = p_W - p_WBo
        r = p_W - self._p_WB.take(link_index, axis=0)
        n0, n1, n2 = n_W.T
        r0, r1, r2 = r.T
        a = np.empty((link_index.size, 6))
        np.subtract(n1 * r2, n2 * r1, out=a[:, 0])
        np.subtract(n2 * r0, n0 * r2, out=a[:, 1])
        np.subtract(n0 * r1, n1 * r0, out=a[:, 2])
        np.negative(n_W, out=a[:, 3:])
        d_dq = np.einsum("nk,nkq->nq", a, J.take(pairs.body, axis=0))
        return d, d_dq

    def distances_only(
        self, q: np.ndarray, link_index: np.ndarray, point_index: np.ndarray
    ) -> np.ndarray:
        """Signed distances (N,) metres of cloud points to links, no gradient (see distances)."""
        pairs = self._pairs(link_index, point_index)
        self._set_q(q)
        link_index, p_W = pairs.link_index, pairs.p_W
        if link_index.size > 64 and pairs.single_link:  # one link, e.g. LSO
            link = int(link_index[0])
            return self.sdfs[link].distance(self._to_G(link, p_W))
        return self.field_set.distance(
            link_index, self._pairs_to_G(link_index, p_W, self._R_WG.take(link_index, axis=0)),
            constants=pairs.sdf_constants,
        )

    def _pairs(self, link_index: np.ndarray, point_index: np.ndarray) -> _Pairs:
        """The checked pairs and what distances needs of them besides q, kept for the last
        few pair sets (the solver queries one index set at many configurations)."""
        li = np.asarray(link_index, dtype=np.int64).reshape(-1)
        pi = np.asarray(point_index, dtype=np.int64).reshape(-1)
        key = (li.tobytes(), pi.tobytes())
        pairs = self._pair_memo.get(key)
        if pairs is not None:
            return pairs
        li, pi = self._check_pairs(li, pi)
        body = self._link_body[li]
        pairs = _Pairs(
            link_index=li,
            p_W=self.cloud_W.points.take(pi, axis=0),  # take: faster than fancy indexing
            body=body,
            bodies=np.unique(body).tolist(),
            single_link=bool(li.size and np.all(li == li[0])),
            sdf_constants=self.field_set.query_constants(li),
        )
        self._pair_memo.put(key, pairs)
        return pairs

    def _pairs_to_G(self, link_index: np.ndarray, p_W: np.ndarray, R_WG: np.ndarray) -> np.ndarray:
        """(N, 3) p_G of points p_W (N, 3) in their links' G frames; R_WG (N, 3, 3) gathered.
        A stacked matmul, not _to_G's 2-D product through BLAS: the two agree to a few ulps
        (~1e-17 m), and bit for bit only on some CPUs and BLAS kernels."""
        return np.matmul((p_W - self._p_WG.take(link_index, axis=0))[:, None, :], R_WG)[:, 0]

    def link_distances(self, q: np.ndarray, link: int, point_index: np.ndarray) -> np.ndarray:
        """Signed distances (M,) metres of the given cloud points to one link."""
        self._set_q(q)
        idx = np.asarray(point_index, dtype=np.int64).reshape(-1)
        return self.sdfs[link].distance(self._to_G(link, self.cloud_W.points.take(idx, axis=0)))

    def link_box_distances(self, q: np.ndarray, link: int, point_index: np.ndarray) -> np.ndarray:
        """Distances (M,) metres >= 0 of the given cloud points to one link's mesh bounding box
        (in G): never above their signed distances (link_distances) by more than 1e-6 m (the
        SDF is at least the box distance, up to float32 rounding of the grid), at a fraction
        of the cost, for bounding a search."""
        return self.box_distances_in_link_frame(link, self.points_in_link_frame(q, link, point_index))

    def points_in_link_frame(
        self, q: np.ndarray, link: int, point_index: np.ndarray | None = None, *,
        positions: np.ndarray | None = None,
    ) -> np.ndarray:
        """(M, 3) p_G of the given cloud points in link's geometry frame G, metres, by _to_G as
        link_distances (link_distances(q, link, idx) is sdfs[link].distance of these rows;
        field_set.distance with link agrees to ~1e-15 m). A row may round otherwise, by a few
        ulps, in a batch of another size or on another BLAS kernel. The points are
        point_index (cloud indices) or positions (in cloud_order: cloud_order[positions])."""
        self._set_q(q)
        if positions is not None:
            p_W = self._buckets.points.take(np.asarray(positions, dtype=np.int64).reshape(-1), axis=0)
        else:
            p_W = self.cloud_W.points.take(np.asarray(point_index, dtype=np.int64).reshape(-1), axis=0)
        return self._to_G(link, p_W)

    def box_distances_in_link_frame(self, link: int, p_G: np.ndarray) -> np.ndarray:
        """link_box_distances of points given in link's frame G, (M, 3) -> (M,) metres."""
        excess = np.abs(p_G - self._box_center_G[link]) - self._box_half_G[link]
        np.maximum(excess, 0.0, out=excess)
        return np.sqrt(np.einsum("ij,ij->i", excess, excess))

    def _check_pairs(self, link_index: np.ndarray, point_index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        li = np.asarray(link_index, dtype=np.int64).reshape(-1)
        pi = np.asarray(point_index, dtype=np.int64).reshape(-1)
        if li.shape != pi.shape:
            raise InputError(
                f"link_index {li.shape} and point_index {pi.shape} must have the same length"
            )
        if li.size and (li.min() < 0 or li.max() >= self.num_links):
            raise InputError(f"link_index entries must be in [0, {self.num_links})")
        if pi.size and (pi.min() < 0 or pi.max() >= len(self.cloud_W)):
            raise InputError(f"point_index entries must be in [0, {len(self.cloud_W)})")
        return li, pi

    # ------------------------------------------------------------------ search
    def _box_frames(self, links: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For pruning: world points x map to box coordinates x @ R_k - o_k of links[k] (the
        offset from the box centre, in G): (R (K, 3, 3), o (K, 3)), at self._q."""
        R = self._R_WG[links]
        return R, np.einsum("ki,kij->kj", self._p_WG[links], R) + self._box_center_G[links]

    def _block_box_distance2(self, links: np.ndarray) -> np.ndarray:
        """(K, B) squared distance from each non-empty block centre of the bucket grid to each
        given link's mesh box (in G), m^2, at self._q (for pruning: rounded otherwise than
        the points' p_G). One (B, 3) @ (3, 3K) product for all links."""
        R, offset = self._box_frames(links)
        k = links.size
        excess = self._buckets.block_centres @ R.transpose(1, 0, 2).reshape(3, 3 * k)  # (B, 3K)
        excess -= offset.reshape(-1)
        np.abs(excess, out=excess)
        excess -= self._box_half_G[links].reshape(-1)
        np.maximum(excess, 0.0, out=excess)
        excess *= excess
        d2 = excess[:, 0::3] + excess[:, 1::3]
        d2 += excess[:, 2::3]
        return d2.T

    def _cells_near_links(
        self, links: np.ndarray, deltas: np.ndarray, block_d2: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The non-empty bucket cells that may hold a point within delta_k (metres) of the mesh
        box (in G) of link k, for K links at once: (owner (C,) int in [0, K), cells (C,) indices
        into the non-empty cells, d2 (C,) squared distance of each cell centre to the owner's
        box, m^2), in ascending (owner, cell) order, the order of a cell-by-cell scan. Blocks,
        then cells, are pruned by their centre's distance to the box (1-Lipschitz).
        block_d2: _block_box_distance2(links) when already computed."""
        buckets = self._buckets
        if block_d2 is None:
            block_d2 = self._block_box_distance2(links)
        reach = deltas + buckets.block_half_diagonal + 2.0 * _BOX_SLACK
        owner, blocks = np.nonzero(block_d2 <= (reach * reach)[:, None])  # owner-major
        starts = buckets._block_start[blocks]
        counts = buckets._block_start[blocks + 1] - starts
        cells = buckets._cells_by_block[_concatenated_ranges(starts, counts)]
        owner = np.repeat(owner, counts)
        # ascending (owner, cell)
        n_cells = buckets.cell_start.size
        owner, cells = np.divmod(np.sort(owner * n_cells + cells), n_cells)
        centres = buckets.cell_centres.take(cells, axis=0)
        R, offset = self._box_frames(links)
        excess = np.empty_like(centres)
        bounds = np.searchsorted(owner, np.arange(links.size + 1))
        for k in np.flatnonzero(bounds[1:] > bounds[:-1]):
            lo, hi = bounds[k], bounds[k + 1]
            np.matmul(centres[lo:hi], R[k], out=excess[lo:hi])
        excess -= offset.take(owner, axis=0)
        np.abs(excess, out=excess)
        excess -= self._box_half_G[links].take(owner, axis=0)
        np.maximum(excess, 0.0, out=excess)
        d2 = np.einsum("ij,ij->i", excess, excess)
        reach = deltas + self._cell_half_diagonal + _BOX_SLACK
        keep = d2 <= (reach * reach).take(owner)
        return owner[keep], cells[keep], d2[keep]

    def _link_frames(self, links: np.ndarray, owner: np.ndarray, p_W: np.ndarray) -> np.ndarray:
        """(P, 3) p_G of world points p_W (P, 3) in the frame of links[owner], owner sorted:
        one (M, 3) @ (3, 3) product per link, as _to_G (agreeing with it to a few ulps,
        ~1e-17 m: BLAS may round a row otherwise in a batch of another size)."""
        p_G = np.empty_like(p_W)
        bounds = np.searchsorted(owner, np.arange(links.size + 1))
        for k in np.flatnonzero(bounds[1:] > bounds[:-1]):
            a, b = bounds[k], bounds[k + 1]
            link = links[k]
            p_G[a:b] = (p_W[a:b] - self._p_WG[link]) @ self._R_WG[link]
        return p_G

    def _points_of_cells(
        self, links: np.ndarray, deltas: np.ndarray, owner: np.ndarray, cells: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The points of the given cells (owner sorted) within delta of their owner link's mesh
        box: (owner (P,), cloud indices (P,), p_G (P, 3)), in cell then bucket order."""
        buckets = self._buckets
        counts = buckets.cell_count[cells]
        pos = _concatenated_ranges(buckets.cell_start[cells], counts)
        owner = np.repeat(owner, counts)
        p_G = self._link_frames(links, owner, buckets.points.take(pos, axis=0))
        excess = np.abs(p_G - self._box_center_G[links].take(owner, axis=0))
        excess -= self._box_half_G[links].take(owner, axis=0)
        np.maximum(excess, 0.0, out=excess)
        bound = deltas + _BOX_SLACK
        near = np.einsum("ij,ij->i", excess, excess) <= (bound * bound).take(owner)
        return owner[near], buckets.order[pos[near]], p_G[near]

    def _points_near_links(
        self, links: np.ndarray, deltas: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each given link k (K links, each with its own delta_k, metres), every cloud point
        whose distance to the link's mesh box (in G) is <= delta_k: a superset of the points
        with signed distance <= delta_k (the SDF is never below the distance to the mesh box).
        Returns (owner (P,) int in [0, K), cloud indices (P,), p_G (P, 3) in the owner link's
        frame), grouped by owner in ascending order, each group in bucket-cell scan order."""
        links = np.asarray(links, dtype=np.int64)
        deltas = np.asarray(deltas, dtype=np.float64)
        owner, cells, _ = self._cells_near_links(links, deltas)
        return self._points_of_cells(links, deltas, owner, cells)

    @staticmethod
    def _group_minima(values: np.ndarray, owner: np.ndarray, n_groups: int):
        """Per group of sorted owner: (groups present (G,), their minima (G,), position of the
        first value reaching each minimum (G,))."""
        sizes = np.bincount(owner, minlength=n_groups)
        present = np.flatnonzero(sizes)
        starts = (np.cumsum(sizes) - sizes)[present]
        least = np.minimum.reduceat(values, starts)
        hits = np.flatnonzero(values == np.repeat(least, sizes[present]))
        return present, least, hits[np.searchsorted(hits, starts)]

    def deepest_points(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For every link, the cloud point of least signed distance over the whole cloud.

        Returns point_index (L,) int and d (L,) metres (negative = penetrating). Exact up
        to SDF interpolation: points are pruned by their distance to the link's box.
        """
        self._set_q(q)
        key = self._q.tobytes()
        memo = self._deepest_memo.get(key)
        if memo is not None:  # a q of a recent call
            return memo[0].copy(), memo[1].copy()
        n_links = self.num_links
        rows = np.arange(n_links)
        buckets = self._buckets
        block_d2 = self._block_box_distance2(rows)
        # an upper bound of each minimum from two seeds: a point of the block nearest the
        # link's box and the link's previous deepest point (one packed-SDF call for all)
        seeds = np.column_stack([buckets.block_seed[np.argmin(block_d2, axis=1)], self._last_deepest])
        seed_links = np.repeat(rows, 2)
        p_W = self.cloud_W.points.take(seeds.ravel(), axis=0)
        upper = self.field_set.distance(
            seed_links, self._pairs_to_G(seed_links, p_W, self._R_WG.take(seed_links, axis=0))
        ).reshape(n_links, 2)
        k = np.argmin(upper, axis=1)
        out_i = seeds[rows, k]
        out_d = upper[rows, k]
        # tighter bounds from one point of each block nearest the link's box, before the
        # blocks are opened (far links' seeds left ten times the cells of the final search)
        reach = np.sqrt(block_d2.min(axis=1)) + _TIGHTEN_REACH * buckets.block_half_diagonal
        probe_owner, probe_block = np.nonzero(block_d2 <= (reach * reach)[:, None])
        probe = buckets.block_seed[probe_block]
        d = self.field_set.distance(
            probe_owner,
            self._pairs_to_G(probe_owner, self.cloud_W.points.take(probe, axis=0),
                             self._R_WG.take(probe_owner, axis=0)),
        )
        found, least, first = self._group_minima(d, probe_owner, n_links)
        better = least < out_d[found]
        out_i[found[better]] = probe[first[better]]
        out_d[found[better]] = least[better]
        owner, cells, cell_d2 = self._cells_near_links(rows, np.maximum(out_d, 0.0), block_d2)
        if owner.size:
            # tighter bounds from one point of each candidate cell nearest the link's box:
            # the seeds' bounds left four times the points of the exact bounds to evaluate
            present, nearest_d2, _ = self._group_minima(cell_d2, owner, n_links)
            sizes = np.bincount(owner, minlength=n_links)[present]
            reach = np.sqrt(nearest_d2) + _TIGHTEN_REACH * self._cell_half_diagonal
            probe = np.flatnonzero(cell_d2 <= np.repeat(reach * reach, sizes))
            pos = buckets.cell_start[cells[probe]]
            probe_owner = owner[probe]
            p_G = self._link_frames(rows, probe_owner, buckets.points.take(pos, axis=0))
            found, least, first = self._group_minima(
                self.field_set.distance(probe_owner, p_G), probe_owner, n_links
            )
            better = least < out_d[found]
            out_i[found[better]] = buckets.order[pos[first[better]]]
            out_d[found[better]] = least[better]
            deltas = np.maximum(out_d, 0.0)
            reach = deltas + self._cell_half_diagonal + _BOX_SLACK
            keep = cell_d2 <= (reach * reach).take(owner)
            # every point that may beat the bound, all links in one packed-SDF call
            owner, idx, p_G = self._points_of_cells(rows, deltas, owner[keep], cells[keep])
            if owner.size:
                d = self.field_set.distance(owner, p_G)
                found, least, first = self._group_minima(d, owner, n_links)
                better = least < out_d[found]
                out_i[found[better]] = idx[first[better]]
                out_d[found[better]] = least[better]
        self._last_deepest[:] = out_i
        self._deepest_memo.put(key, (out_i.copy(), out_d.copy()))
        return out_i, out_d

    def points_within(self, q: np.ndarray, link: int, distance: float) -> tuple[np.ndarray, np.ndarray]:
        """Cloud points with signed distance <= distance (metres) to link: (indices (M,), d (M,))."""
        return self.points_within_links(q, [link], distance)[0]

    def points_within_links(
        self, q: np.ndarray, links: Sequence[int], distance: float
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """points_within for several links in one search: [(indices (M_k,), d (M_k,))] per link."""
        self._set_q(q)
        links = np.asarray(links, dtype=np.int64).reshape(-1)
        distance = float(distance)
        owner, idx, p_G = self._points_near_links(links, np.full(links.size, distance))
        d = self.field_set.distance(links[owner], p_G) if owner.size else np.empty(0)
        keep = d <= distance
        owner, idx, d = owner[keep], idx[keep], d[keep]
        bounds = np.searchsorted(owner, np.arange(links.size + 1))
        return [(idx[a:b], d[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]

    def nearest_points(self, point_index: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The k cloud points nearest cloud point point_index, as a set: (indices (k,) in no
        particular order, their squared distances (k,) m^2). The same set as
        cloud_W.nearest(p, k) (up to distance ties, within rounding, at the k-th place), from the bucket
        grid instead of a KD-tree walk (several times faster for k in the thousands). The
        last _NEAREST_MEMO answers are kept (LSO asks again for a link's unchanged deepest
        point: 40-60 % of its calls in the Table I solves)."""
        pos, d2 = self.nearest_positions(point_index, k)
        return self._buckets.order[pos], d2

    def nearest_positions(self, point_index: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """nearest_points as positions in cloud_order (cloud_order[positions] are its indices,
        in the same order): gathers by position read neighbouring memory."""
        n = len(self.cloud_W)
        k = int(min(max(k, 1), n))
        key = (int(point_index), k)
        memo = self._nearest_memo.get(key)
        if memo is not None:
            return memo[0].copy(), memo[1].copy()
        pos, d2 = self._nearest_points(int(point_index), k)
        self._nearest_memo.put(key, (pos.copy(), d2.copy()))
        return pos, d2

    @property
    def cloud_order(self) -> np.ndarray:
        """(P,) the cloud index at each position of the bucket grid's point order (points of
        one bucket cell are neighbours in memory there)."""
        return self._buckets.order

    def _nearest_points(self, point_index: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """nearest_positions without its memo, 1 <= k <= cloud size."""
        n = len(self.cloud_W)
        p = self.cloud_W.points[point_index]
        buckets = self._buckets
        r = self._knn_radius.get(k, buckets.cell * max(1.0, np.sqrt(k) / 4.0))
        while True:
            ids, centres = buckets.cells_in_box(p - r, p + r)
            # only cells that can hold a point within r (centre within r + half diagonal)
            reach = r + self._cell_half_diagonal + _BOX_SLACK
            offset = centres - p
            ids = ids[np.einsum("ij,ij->i", offset, offset) <= reach * reach]
            pos = buckets.positions_of_cells(ids)
            diff = buckets.points.take(pos, axis=0) - p
            d2 = np.einsum("ij,ij->i", diff, diff)
            inside = np.flatnonzero(d2 <= r * r)
            if inside.size >= k or pos.size == n:
                break
            r *= 1.5
        if pos.size == n and inside.size < k:
            inside = np.arange(n)
        pos, d2 = pos[inside], d2[inside]
        if pos.size > k:
            keep = np.argpartition(d2, k - 1)[:k]
            pos, d2 = pos[keep], d2[keep]
        # next time start a little above the radius this query needed
        self._knn_radius[k] = 1.15 * float(np.sqrt(d2.max())) + 1e-9
        return pos, d2

    def neighbourhood(
        self, q: np.ndarray, link: int, point_index: int, k: int = 2000
    ) -> tuple[np.ndarray, np.ndarray]:
        """The k cloud points nearest cloud point point_index (the LSO neighbourhood) and
        their signed distances to link: (indices (k,), d (k,))."""
        idx = self.cloud_W.nearest(self.cloud_W.points[int(point_index)], k)
        return idx, self.link_distances(q, link, idx)
