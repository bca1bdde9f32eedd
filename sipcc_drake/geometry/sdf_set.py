"""Several signed distance fields packed for one vectorized query over mixed fields.

The solver asks for small batches of (link, point) pairs spread over all links (tens of
pairs over 13-43 links); one SignedDistanceField call per link costs far more in numpy
call overhead than in arithmetic. The set stores every grid in one flat float32 array,
with per-field origin, spacing, shape, strides and offset gathered per query point, so one
trilinear evaluation handles all pairs. Values are SignedDistanceField's, including its
outside-the-grid lower bound: the same floating-point operations on the same values, which
agree with it to ~1e-15 m (the tests' tolerance; other memory layouts may let numpy round a
reduction otherwise). Signed distances are in metres, negative inside.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.geometry.sdf import CORNERS, QUERY_CHUNK, SignedDistanceField, interpolate_corners


class SignedDistanceFieldSet:
    """The fields of several links, each in its own frame G_l, queried together.

    fields: L SignedDistanceFields. Queries take field_index (N,) int in [0, L) and
    p_GQ (N, 3): point i is expressed in the frame of field field_index[i], metres.
    """

    def __init__(self, fields: Sequence[SignedDistanceField]) -> None:
        fields = list(fields)
        if not fields:
            raise InputError("SignedDistanceFieldSet: fields is empty; give at least one field")
        for i, f in enumerate(fields):
            if not isinstance(f, SignedDistanceField):
                raise InputError(
                    f"SignedDistanceFieldSet: fields[{i}] is {type(f).__name__}, "
                    "expected a SignedDistanceField"
                )
        self.fields = fields
        sizes = np.array([f.values.size for f in fields], dtype=np.int64)
        #: (L,) start of each field's values in `values`.
        self.offsets = np.zeros(len(fields), dtype=np.int64)
        np.cumsum(sizes[:-1], out=self.offsets[1:])
        #: (sum of node counts,) float32: every field's values, C order, one after another.
        self.values = np.concatenate([f.values for f in fields])
        shapes = np.array([f.shape for f in fields], dtype=np.int64)  # (L, 3)
        strides = np.column_stack(
            [shapes[:, 1] * shapes[:, 2], shapes[:, 2], np.ones(len(fields), dtype=np.int64)]
        )
        # per-field constants, laid out (K, L) so one gather gives them all as (K, N) rows:
        # floats: origin (3), 1 / spacing, last node index (3); ints: the 8 corner offsets
        # into `values`, the x and y strides, the last cell index (3)
        corners = (CORNERS @ strides.T) + self.offsets[None, :]  # (8, L)
        self._float_constants = np.vstack(
            [
                np.array([f.origin for f in fields]).T,
                np.array([1.0 / f.spacing for f in fields])[None, :],
                (shapes.astype(np.float64) - 1.0).T,
            ]
        )
        self._int_constants = np.ascontiguousarray(
            np.vstack([corners, strides[:, :2].T, (shapes - 2).T]), dtype=np.int64
        )
        # (L, 7) rows for points off the grid: spacing, mesh_upper (3), mesh_lower (3)
        self._outside_constants = np.column_stack(
            [
                np.array([f.spacing for f in fields]),
                np.array([f.mesh_upper for f in fields]),
                np.array([f.mesh_lower for f in fields]),
            ]
        )

    def __len__(self) -> int:
        return len(self.fields)

    @property
    def nbytes(self) -> int:
        """Memory held by the packed grid values, bytes."""
        return int(self.values.nbytes)

    # ------------------------------------------------------------------ queries
    def distance(
        self, field_index: np.ndarray, p_GQ: np.ndarray, *, constants: QueryConstants | None = None
    ) -> np.ndarray:
        """Signed distance (N,) metres of points p_GQ (N, 3) to their fields, negative inside.

        ``fields[field_index[i]].distance(p_GQ[i])`` for every i (to ~1e-15 m). constants:
        query_constants(field_index), for a field_index queried again and again.
        """
        return self._evaluate(field_index, p_GQ, False, constants)[0]

    def distance_and_gradient(
        self, field_index: np.ndarray, p_GQ: np.ndarray, *, constants: QueryConstants | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (N,) and its gradient (N, 3) w.r.t. p_GQ, each in its field's G.

        SignedDistanceField.distance_and_gradient per point, to rounding (see there for the
        outside-the-grid bound). The gradient is a transposed (3, N) buffer, as there.
        constants: as for distance.
        """
        return self._evaluate(field_index, p_GQ, True, constants)  # type: ignore[return-value]

    def query_constants(self, field_index: np.ndarray) -> QueryConstants:
        """The per-point field constants of a field_index (N,), checked and gathered once:
        pass them to distance / distance_and_gradient with the same field_index (the
        solver queries one index set at many configurations)."""
        idx = np.asarray(field_index, dtype=np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= len(self.fields)):
            raise InputError(f"SignedDistanceFieldSet: field_index entries must be in [0, {len(self)})")
        return QueryConstants(
            idx,
            self._float_constants.take(idx, axis=1),
            self._int_constants.take(idx, axis=1),
            self._outside_constants.take(idx, axis=0),
        )

    def _evaluate(
        self,
        field_index: np.ndarray,
        p_GQ: np.ndarray,
        want_gradient: bool,
        constants: QueryConstants | None = None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        p = np.asarray(p_GQ, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            p = p.reshape(-1, 3)
        n = p.shape[0]
        if constants is None:
            idx = np.asarray(field_index, dtype=np.int64).reshape(-1)
            if idx.size == 1 and n != 1:
                idx = np.full(n, int(idx[0]), dtype=np.int64)
            if idx.size != n:
                raise InputError(
                    f"SignedDistanceFieldSet: field_index has {idx.size} entries for {n} points"
                )
            constants = self.query_constants(idx)
        elif constants.field_index.size != n:
            raise InputError(
                f"SignedDistanceFieldSet: constants are for {constants.field_index.size} points, got {n}"
            )
        d = np.empty(n)
        grad = np.empty((3, n)) if want_gradient else None
        if n <= QUERY_CHUNK:
            self._evaluate_chunk(constants.float_rows, constants.int_rows, constants.outside_rows, p, d, grad)
        else:
            for start in range(0, n, QUERY_CHUNK):
                stop = min(start + QUERY_CHUNK, n)
                self._evaluate_chunk(
                    constants.float_rows[:, start:stop], constants.int_rows[:, start:stop],
                    constants.outside_rows[start:stop], p[start:stop], d[start:stop],
                    None if grad is None else grad[:, start:stop],
                )
        return d, (None if grad is None else grad.T)

    def _evaluate_chunk(
        self, fc: np.ndarray, ic: np.ndarray, oc: np.ndarray, p: np.ndarray, d: np.ndarray,
        grad: np.ndarray | None,
    ) -> None:
        """SignedDistanceField._evaluate_chunk with the field constants gathered per point:
        fc (7, n), ic (13, n), oc (n, 7) (the same operations on the same values: the results
        agree to rounding)."""
        inv_h = fc[3]
        u = p.T - fc[0:3]
        u *= inv_h  # grid coordinates
        uc = np.minimum(np.maximum(u, 0.0), fc[4:7])  # clamped to the grid box
        base = uc.astype(np.int64)
        np.minimum(base, ic[10:13], out=base)
        f = uc - base
        flat = base[0] * ic[8]
        flat += base[1] * ic[9]
        flat += base[2]
        c = np.take(self.values, ic[0:8] + flat).astype(np.float64)  # (8, n)
        interpolate_corners(c, f, d, grad)
        if grad is not None:
            grad *= inv_h
        off_grid = u != uc
        outside = np.flatnonzero(off_grid[0] | off_grid[1] | off_grid[2])
        if outside.size:
            self._outside(oc[outside], p[outside], u[:, outside] - uc[:, outside],
                          off_grid[:, outside], outside, d, grad)

    def _outside(
        self,
        oc: np.ndarray,
        po: np.ndarray,
        du: np.ndarray,
        off_grid: np.ndarray,
        idx: np.ndarray,
        d: np.ndarray,
        grad: np.ndarray | None,
    ) -> None:
        """SignedDistanceField._outside (lower bounds off the grid) with per-point fields.

        oc (k, 7) the fields' outside constants, po (k, 3) the points off the grid; du (3, k)
        their grid coordinates minus the clamped ones (exactly 0 where not clamped, so e
        needs no mask); off_grid (3, k) du != 0; idx (k,) their columns in d, grad.
        """
        clamped = off_grid.T
        e = (du * oc[:, 0]).T  # p - clamp(p), (k, 3) F order
        dc = np.maximum(d[idx], 0.0)
        d_clamp = np.sqrt(dc * dc + np.einsum("ij,ij->i", e, e))
        eb = np.maximum(po - oc[:, 1:4], 0.0) + np.minimum(po - oc[:, 4:7], 0.0)
        d_box = np.sqrt(np.einsum("ij,ij->i", eb, eb))
        use_box = d_box > d_clamp
        d[idx] = np.where(use_box, d_box, d_clamp)
        if grad is not None:
            g = grad[:, idx].T
            g[clamped] = 0.0
            g_clamp = (dc[:, None] * g + e) / np.maximum(d_clamp, 1e-300)[:, None]
            g_box = eb / np.maximum(d_box, 1e-300)[:, None]
            grad[:, idx] = np.where(use_box[:, None], g_box, g_clamp).T


@dataclass(frozen=True)
class QueryConstants:
    """SignedDistanceFieldSet.query_constants: a field_index (N,) and its gathered per-point
    constants (float rows (7, N), int rows (13, N), off-grid rows (N, 7))."""

    field_index: np.ndarray
    float_rows: np.ndarray
    int_rows: np.ndarray
    outside_rows: np.ndarray
