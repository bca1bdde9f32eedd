"""Signed distances between robot links (SDF grids) and a fixed object point cloud.

This is what the SIPCC solver evaluates: g(q, y) for index points y of the object cloud,
its gradient in q, and each link's deepest cloud point (the maximum-violation oracle).
The object is fixed in world; each link l carries an SDF in its geometry frame G_l,
rigidly attached to body B_l at X_BG. Signed distances are metres, negative inside a link.

The link poses and body Jacobians come from link_kinematics.LinkKinematics, the cloud's grid
and its k-nearest search from cloud_grid.CloudGrid; this module holds the distance queries at
given pairs and the searches over the whole cloud that prune by the links' mesh boxes. (About
400 lines: the searches share the pair and box bookkeeping of the queries.)
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from sipcc_drake.errors import InputError
from sipcc_drake.geometry.cloud_grid import BOX_SLACK, CloudGrid, concatenated_ranges
from sipcc_drake.geometry.link_kinematics import LinkKinematics
from sipcc_drake.geometry.point_cloud import ObjectPointCloud
from sipcc_drake.geometry.recent import RecentResults
from sipcc_drake.geometry.sdf import SignedDistanceField
from sipcc_drake.geometry.sdf_set import QueryConstants, SignedDistanceFieldSet

logger = logging.getLogger(__name__)

#: deepest_points results kept for repeated q (a few line-search trials back).
_DEEPEST_MEMO = 8

#: deepest_points tightens its bounds with one point of each candidate cell whose centre is
#: within this many cell half diagonals of the link box's nearest candidate cell (0.5 left
#: 66k SDF evaluations in the bowl close solve's searches, 4: 111k, the exact bounds: 47k).
_TIGHTEN_REACH = 0.5


@dataclass(frozen=True)
class _Pairs:
    """A checked set of (link, cloud point) pairs and what distances needs of it besides q."""

    link_index: np.ndarray  # (N,) int64
    p_W: np.ndarray  # (N, 3) the cloud points, m
    body: np.ndarray  # (N,) each pair's distinct-body index
    bodies: list[int]  # the distinct bodies present
    single_link: bool  # every pair on one link
    sdf_constants: QueryConstants  # field_set.query_constants(link_index)


#: Pair sets whose checks and gathers distances keeps (the MPCC's, the line search's, ...).
_PAIR_MEMO = 4


def _group_minima(values: np.ndarray, owner: np.ndarray, n_groups: int):
    """Per group of sorted owner: (groups present (G,), their minima (G,), position of the
    first value reaching each minimum (G,))."""
    sizes = np.bincount(owner, minlength=n_groups)
    present = np.flatnonzero(sizes)
    starts = (np.cumsum(sizes) - sizes)[present]
    least = np.minimum.reduceat(values, starts)
    hits = np.flatnonzero(values == np.repeat(least, sizes[present]))
    return present, least, hits[np.searchsorted(hits, starts)]


class RobotObjectDistance:
    """Signed distances from a world-fixed object cloud to the links of a robot.

    plant: a finalized float MultibodyPlant (this object keeps its own context).
    links: [(body, X_BG)], the collision geometry pose G in body B (RigidTransform).
    sdfs: one SignedDistanceField per link, in its G frame (same order as links).
    cloud_W: the object's point cloud in world.
    q everywhere is the plant's full position vector, (nq,).
    kinematics: the links' LinkKinematics; grid: the cloud's CloudGrid (cells of bucket_size m,
    default max(4 x cloud_res, 2 mm)).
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
        self.kinematics = LinkKinematics(plant, links)
        self.plant = plant
        self.context = self.kinematics.context
        self.bodies = self.kinematics.bodies
        self.X_BG = self.kinematics.X_BG
        self.sdfs = list(sdfs)
        #: all link fields packed for one vectorized query over mixed links.
        self.field_set = SignedDistanceFieldSet(self.sdfs)
        self.cloud_W = cloud_W
        self.nq = plant.num_positions()
        if bucket_size is None:
            bucket_size = max(4.0 * cloud_W.cloud_res, 2e-3)
        self.grid = CloudGrid(cloud_W.points, bucket_size)
        # per-link constants in G: mesh box centre and half extents
        self._box_center_G = np.array([s.center for s in self.sdfs])
        self._box_half_G = np.array([0.5 * (s.mesh_upper - s.mesh_lower) for s in self.sdfs])
        self._last_deepest = np.zeros(len(links), dtype=np.int64)
        #: q bytes -> (indices, distances) of the last _DEEPEST_MEMO deepest_points calls: the
        #: line search asks again at the full step for its violating points after evaluating
        #: other trials (up to 3 calls later in the bowl close solve)
        self._deepest_memo: RecentResults[tuple[np.ndarray, np.ndarray]] = RecentResults(_DEEPEST_MEMO)
        #: (link bytes, point bytes) -> _Pairs of the last _PAIR_MEMO pair sets
        self._pair_memo: RecentResults[_Pairs] = RecentResults(_PAIR_MEMO)

    @property
    def num_links(self) -> int:
        """Number of links L."""
        return len(self.sdfs)

    def pose_of_link(self, q: np.ndarray, link: int) -> RigidTransform:
        """X_WG of link's geometry frame at configuration q."""
        return self.kinematics.pose_of_link(q, link)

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
        self.kinematics.set_q(q)
        link_index, p_W = pairs.link_index, pairs.p_W
        R_WG = self.kinematics.R_WG.take(link_index, axis=0)
        p_G = self.kinematics.pairs_to_G(link_index, p_W, R_WG)
        d, g_G = self.field_set.distance_and_gradient(link_index, p_G, constants=pairs.sdf_constants)
        n_W = np.matmul(g_G[:, None, :], R_WG.transpose(0, 2, 1))[:, 0]  # R_WG g_G
        J = self.kinematics.body_jacobians(pairs.bodies)
        # -n.(v_Bo + w x r) = (n x r).w - n.v_Bo, r = p_W - p_WBo
        r = p_W - self.kinematics.p_WB.take(link_index, axis=0)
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
        self.kinematics.set_q(q)
        link_index, p_W = pairs.link_index, pairs.p_W
        if link_index.size > 64 and pairs.single_link:  # one link, e.g. LSO
            link = int(link_index[0])
            return self.sdfs[link].distance(self.kinematics.to_G(link, p_W))
        kinematics = self.kinematics
        return self.field_set.distance(
            link_index, kinematics.pairs_to_G(link_index, p_W, kinematics.R_WG.take(link_index, axis=0)),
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
        body = self.kinematics.link_body[li]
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

    def link_distances(self, q: np.ndarray, link: int, point_index: np.ndarray) -> np.ndarray:
        """Signed distances (M,) metres of the given cloud points to one link."""
        self.kinematics.set_q(q)
        idx = np.asarray(point_index, dtype=np.int64).reshape(-1)
        return self.sdfs[link].distance(self.kinematics.to_G(link, self.cloud_W.points.take(idx, axis=0)))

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
        """(M, 3) p_G of the given cloud points in link's geometry frame G, metres, by
        LinkKinematics.to_G as link_distances (link_distances(q, link, idx) is
        sdfs[link].distance of these rows; field_set.distance with link agrees to ~1e-15 m).
        A row may round otherwise, by a few ulps, in a batch of another size or on another
        BLAS kernel. The points are point_index (cloud indices) or positions (in cloud_order:
        cloud_order[positions])."""
        self.kinematics.set_q(q)
        if positions is not None:
            p_W = self.grid.points.take(np.asarray(positions, dtype=np.int64).reshape(-1), axis=0)
        else:
            p_W = self.cloud_W.points.take(np.asarray(point_index, dtype=np.int64).reshape(-1), axis=0)
        return self.kinematics.to_G(link, p_W)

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
        offset from the box centre, in G): (R (K, 3, 3), o (K, 3)), at the kinematics' q."""
        R = self.kinematics.R_WG[links]
        return R, np.einsum("ki,kij->kj", self.kinematics.p_WG[links], R) + self._box_center_G[links]

    def _block_box_distance2(self, links: np.ndarray) -> np.ndarray:
        """(K, B) squared distance from each non-empty block centre of the grid to each given
        link's mesh box (in G), m^2, at the kinematics' q (for pruning: rounded otherwise than
        the points' p_G)."""
        R, offset = self._box_frames(links)
        return self.grid.block_box_distance2(R, offset, self._box_half_G[links])

    def _cells_near_links(
        self, links: np.ndarray, deltas: np.ndarray, block_d2: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The grid cells that may hold a point within delta_k (metres) of the mesh box (in G)
        of link k, for K links at once: CloudGrid.cells_near_boxes of the links' boxes.
        block_d2: _block_box_distance2(links) when already computed."""
        R, offset = self._box_frames(links)
        return self.grid.cells_near_boxes(R, offset, self._box_half_G[links], deltas, block_d2)

    def _points_of_cells(
        self, links: np.ndarray, deltas: np.ndarray, owner: np.ndarray, cells: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The points of the given cells (owner sorted) within delta of their owner link's mesh
        box: (owner (P,), cloud indices (P,), p_G (P, 3)), in cell then bucket order."""
        grid = self.grid
        counts = grid.cell_count[cells]
        pos = concatenated_ranges(grid.cell_start[cells], counts)
        owner = np.repeat(owner, counts)
        p_G = self.kinematics.link_frames(links, owner, grid.points.take(pos, axis=0))
        excess = np.abs(p_G - self._box_center_G[links].take(owner, axis=0))
        excess -= self._box_half_G[links].take(owner, axis=0)
        np.maximum(excess, 0.0, out=excess)
        bound = deltas + BOX_SLACK
        near = np.einsum("ij,ij->i", excess, excess) <= (bound * bound).take(owner)
        return owner[near], grid.order[pos[near]], p_G[near]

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

    def deepest_points(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For every link, the cloud point of least signed distance over the whole cloud.

        Returns point_index (L,) int and d (L,) metres (negative = penetrating). Exact up
        to SDF interpolation: points are pruned by their distance to the link's box.
        """
        kinematics, grid = self.kinematics, self.grid
        kinematics.set_q(q)
        key = kinematics.q.tobytes()
        memo = self._deepest_memo.get(key)
        if memo is not None:  # a q of a recent call
            return memo[0].copy(), memo[1].copy()
        n_links = self.num_links
        rows = np.arange(n_links)
        block_d2 = self._block_box_distance2(rows)
        # an upper bound of each minimum from two seeds: a point of the block nearest the
        # link's box and the link's previous deepest point (one packed-SDF call for all)
        seeds = np.column_stack([grid.block_seed[np.argmin(block_d2, axis=1)], self._last_deepest])
        seed_links = np.repeat(rows, 2)
        p_W = self.cloud_W.points.take(seeds.ravel(), axis=0)
        upper = self.field_set.distance(
            seed_links, kinematics.pairs_to_G(seed_links, p_W, kinematics.R_WG.take(seed_links, axis=0))
        ).reshape(n_links, 2)
        k = np.argmin(upper, axis=1)
        out_i = seeds[rows, k]
        out_d = upper[rows, k]
        # tighter bounds from one point of each block nearest the link's box, before the
        # blocks are opened (far links' seeds left ten times the cells of the final search)
        reach = np.sqrt(block_d2.min(axis=1)) + _TIGHTEN_REACH * grid.block_half_diagonal
        probe_owner, probe_block = np.nonzero(block_d2 <= (reach * reach)[:, None])
        probe = grid.block_seed[probe_block]
        d = self.field_set.distance(
            probe_owner,
            kinematics.pairs_to_G(probe_owner, self.cloud_W.points.take(probe, axis=0),
                                  kinematics.R_WG.take(probe_owner, axis=0)),
        )
        found, least, first = _group_minima(d, probe_owner, n_links)
        better = least < out_d[found]
        out_i[found[better]] = probe[first[better]]
        out_d[found[better]] = least[better]
        owner, cells, cell_d2 = self._cells_near_links(rows, np.maximum(out_d, 0.0), block_d2)
        if owner.size:
            # tighter bounds from one point of each candidate cell nearest the link's box:
            # the seeds' bounds left four times the points of the exact bounds to evaluate
            present, nearest_d2, _ = _group_minima(cell_d2, owner, n_links)
            sizes = np.bincount(owner, minlength=n_links)[present]
            reach = np.sqrt(nearest_d2) + _TIGHTEN_REACH * grid.cell_half_diagonal
            probe = np.flatnonzero(cell_d2 <= np.repeat(reach * reach, sizes))
            pos = grid.cell_start[cells[probe]]
            probe_owner = owner[probe]
            p_G = kinematics.link_frames(rows, probe_owner, grid.points.take(pos, axis=0))
            found, least, first = _group_minima(
                self.field_set.distance(probe_owner, p_G), probe_owner, n_links
            )
            better = least < out_d[found]
            out_i[found[better]] = grid.order[pos[first[better]]]
            out_d[found[better]] = least[better]
            deltas = np.maximum(out_d, 0.0)
            reach = deltas + grid.cell_half_diagonal + BOX_SLACK
            keep = cell_d2 <= (reach * reach).take(owner)
            # every point that may beat the bound, all links in one packed-SDF call
            owner, idx, p_G = self._points_of_cells(rows, deltas, owner[keep], cells[keep])
            if owner.size:
                d = self.field_set.distance(owner, p_G)
                found, least, first = _group_minima(d, owner, n_links)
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
        self.kinematics.set_q(q)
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
        grid keeps its last answers (CloudGrid.nearest_positions)."""
        pos, d2 = self.nearest_positions(point_index, k)
        return self.grid.order[pos], d2

    def nearest_positions(self, point_index: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """nearest_points as positions in cloud_order (cloud_order[positions] are its indices,
        in the same order): gathers by position read neighbouring memory."""
        return self.grid.nearest_positions(point_index, k)

    @property
    def cloud_order(self) -> np.ndarray:
        """(P,) the cloud index at each position of the bucket grid's point order (points of
        one bucket cell are neighbours in memory there)."""
        return self.grid.order

    def neighbourhood(
        self, q: np.ndarray, link: int, point_index: int, k: int = 2000
    ) -> tuple[np.ndarray, np.ndarray]:
        """The k cloud points nearest cloud point point_index (the LSO neighbourhood) and
        their signed distances to link: (indices (k,), d (k,))."""
        idx = self.cloud_W.nearest(self.cloud_W.points[int(point_index)], k)
        return idx, self.link_distances(q, link, idx)
