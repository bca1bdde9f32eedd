"""A point cloud bucketed on a regular world grid: box queries, box pruning, k-nearest search.

The object cloud is fixed in world, so its points are sorted once by grid cell (CSR over all
cells, grouped in blocks of BLOCK^3 cells). A box, or the cells near K oriented boxes, or the k
points nearest a cloud point are then found by cell arithmetic instead of a KD-tree walk.
Positions index the grid's point order (``points``); ``order[position]`` is the cloud index.
"""

from __future__ import annotations

import numpy as np

from sipcc_drake.geometry.recent import RecentResults

#: Slack on box-prefilter comparisons, metres (covers float32 rounding of grid values).
BOX_SLACK = 1e-6

#: Cells per block edge of the grid (blocks prune searches of large boxes).
BLOCK = 4

#: nearest_positions answers kept (2000 points each: 32 kB).
NEAREST_MEMO = 128


def concatenated_ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """starts[i] .. starts[i] + lengths[i] - 1 for all i, concatenated (all lengths > 0)."""
    total = int(lengths.sum())
    if total == 0:
        return np.empty(0, dtype=np.int64)
    out = np.ones(total, dtype=np.int64)
    out[0] = starts[0]
    ends = np.cumsum(lengths)[:-1]
    out[ends] = starts[1:] - (starts[:-1] + lengths[:-1]) + 1
    return np.cumsum(out)


class CloudGrid:
    """The cloud's points (P, 3), metres in world, bucketed on a grid of cubic cells of edge
    ``cell`` metres, for fetching the points inside an axis-aligned world box without a
    KD-tree walk."""

    def __init__(self, points: np.ndarray, cell: float) -> None:
        #: (P, 3) the cloud points in cloud index order (not copied)
        self.cloud_points = points
        self.cell = float(cell)
        #: half diagonal of a cell, m
        self.cell_half_diagonal = 0.5 * np.sqrt(3.0) * cell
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
        # BLOCK^3 cells so that a large box is searched block by block
        self._nonempty = np.flatnonzero(counts)
        self._nonempty_ijk = np.column_stack(
            [
                self._nonempty // (self.dims[1] * self.dims[2]),
                (self._nonempty // self.dims[2]) % self.dims[1],
                self._nonempty % self.dims[2],
            ]
        )
        bijk = self._nonempty_ijk // BLOCK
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
        self.block_centres = self.lower + (block_ijk * BLOCK + 0.5 * BLOCK) * self.cell
        self.block_half_diagonal = 0.5 * np.sqrt(3.0) * BLOCK * self.cell
        #: per non-empty cell (in _nonempty order): world centre (C, 3), first position in
        #: self.points and point count (C,)
        self.cell_centres = self.lower + (self._nonempty_ijk + 0.5) * self.cell
        self.cell_start = self.start[self._nonempty]
        self.cell_count = counts[self._nonempty]
        #: (B,) cloud index of one point of each block (the first of its first cell)
        self.block_seed = self.order[self.cell_start[self._cells_by_block[self._block_start[:-1]]]]
        self._knn_radius: dict[int, float] = {}  # k -> search radius that last sufficed, m
        #: (point, k) -> (positions, squared distances) of the last nearest_positions answers
        self._nearest_memo: RecentResults[tuple[np.ndarray, np.ndarray]] = RecentResults(NEAREST_MEMO)

    def __len__(self) -> int:
        return len(self.cloud_points)

    # ------------------------------------------------------------------ boxes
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
        return concatenated_ranges(s, self.start[ids + 1] - s)

    def block_box_distance2(self, R: np.ndarray, offset: np.ndarray, half: np.ndarray) -> np.ndarray:
        """(K, B) squared distance from each non-empty block centre to each of K oriented boxes,
        m^2. Box k: world points x have box coordinates x @ R[k] - offset[k] (R (K, 3, 3),
        offset (K, 3), m) and the box is |coordinate| <= half[k] (K, 3), m. One (B, 3) @ (3, 3K)
        product for all boxes."""
        k = len(R)
        excess = self.block_centres @ R.transpose(1, 0, 2).reshape(3, 3 * k)  # (B, 3K)
        excess -= offset.reshape(-1)
        np.abs(excess, out=excess)
        excess -= half.reshape(-1)
        np.maximum(excess, 0.0, out=excess)
        excess *= excess
        d2 = excess[:, 0::3] + excess[:, 1::3]
        d2 += excess[:, 2::3]
        return d2.T

    def cells_near_boxes(
        self, R: np.ndarray, offset: np.ndarray, half: np.ndarray, deltas: np.ndarray,
        block_d2: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The non-empty cells that may hold a point within delta_k (K,) metres of box k (boxes
        as for block_box_distance2): (owner (C,) int in [0, K), cells (C,) indices into the
        non-empty cells, d2 (C,) squared distance of each cell centre to the owner's box, m^2),
        in ascending (owner, cell) order, the order of a cell-by-cell scan. Blocks, then cells,
        are pruned by their centre's distance to the box (1-Lipschitz).
        block_d2: block_box_distance2(R, offset, half) when already computed."""
        if block_d2 is None:
            block_d2 = self.block_box_distance2(R, offset, half)
        reach = deltas + self.block_half_diagonal + 2.0 * BOX_SLACK
        owner, blocks = np.nonzero(block_d2 <= (reach * reach)[:, None])  # owner-major
        starts = self._block_start[blocks]
        counts = self._block_start[blocks + 1] - starts
        cells = self._cells_by_block[concatenated_ranges(starts, counts)]
        owner = np.repeat(owner, counts)
        # ascending (owner, cell)
        n_cells = self.cell_start.size
        owner, cells = np.divmod(np.sort(owner * n_cells + cells), n_cells)
        centres = self.cell_centres.take(cells, axis=0)
        excess = np.empty_like(centres)
        bounds = np.searchsorted(owner, np.arange(len(R) + 1))
        for k in np.flatnonzero(bounds[1:] > bounds[:-1]):
            lo, hi = bounds[k], bounds[k + 1]
            np.matmul(centres[lo:hi], R[k], out=excess[lo:hi])
        excess -= offset.take(owner, axis=0)
        np.abs(excess, out=excess)
        excess -= half.take(owner, axis=0)
        np.maximum(excess, 0.0, out=excess)
        d2 = np.einsum("ij,ij->i", excess, excess)
        reach = deltas + self.cell_half_diagonal + BOX_SLACK
        keep = d2 <= (reach * reach).take(owner)
        return owner[keep], cells[keep], d2[keep]

    # ------------------------------------------------------------------ k nearest
    def nearest_positions(self, point_index: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The k cloud points nearest cloud point point_index, as a set: (positions (k,) in no
        particular order, their squared distances (k,) m^2); order[positions] are their cloud
        indices. k is clipped to [1, P]. The last NEAREST_MEMO answers are kept (LSO asks again
        for a link's unchanged deepest point: 40-60 % of its calls in the Table I solves)."""
        n = len(self.cloud_points)
        k = int(min(max(k, 1), n))
        key = (int(point_index), k)
        memo = self._nearest_memo.get(key)
        if memo is not None:
            return memo[0].copy(), memo[1].copy()
        pos, d2 = self._nearest_positions(int(point_index), k)
        self._nearest_memo.put(key, (pos.copy(), d2.copy()))
        return pos, d2

    def _nearest_positions(self, point_index: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """nearest_positions without its memo, 1 <= k <= cloud size."""
        n = len(self.cloud_points)
        p = self.cloud_points[point_index]
        r = self._knn_radius.get(k, self.cell * max(1.0, np.sqrt(k) / 4.0))
        while True:
            ids, centres = self.cells_in_box(p - r, p + r)
            # only cells that can hold a point within r (centre within r + half diagonal)
            reach = r + self.cell_half_diagonal + BOX_SLACK
            offset = centres - p
            ids = ids[np.einsum("ij,ij->i", offset, offset) <= reach * reach]
            pos = self.positions_of_cells(ids)
            diff = self.points.take(pos, axis=0) - p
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
