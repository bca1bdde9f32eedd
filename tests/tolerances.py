"""Tolerances for comparing floating point across code paths, and selection checks that allow ties.

Two code paths that compute the same quantity (a batched and a per-link frame change, a packed
and a single SDF, a KD-tree and a brute-force distance) need not round alike: OpenBLAS picks its
kernels by CPU (with FMA or without, other blockings), and numpy's stacked matmul is not its 2-D
one. On the machines seen so far they differ by a few ulps (7e-18 m on 1e-2 m distances); the
tolerances below leave two orders of magnitude over that and stay far below anything the solver
could tell apart (the SDF grids are 1e-3 m, the solver's tolerances 1e-6 and up).

A selection made by comparing such values (points within a distance, the k nearest, the argmax
of a score) is checked up to ties: what is clearly in must be in, what is clearly out must be
out, and only values within the tolerance of the boundary may go either way.
"""

from __future__ import annotations

import numpy as np

#: m: signed distances (|d| < 1 m) and point coordinates from two code paths agree to this.
DISTANCE_ATOL = 1e-15
#: m^2: squared distances between cloud points (< 1 m^2) from two code paths.
SQUARED_DISTANCE_ATOL = 1e-15
#: Dimensionless: SDF gradients (unit length, built from float32 grid differences over h).
GRADIENT_ATOL = 1e-12
#: Oracle scores (order 1: balance and contact terms of unit weight).
SCORE_ATOL = 1e-12
#: Program data of order 1 (bounds, initial guesses, forces, configurations) that a test compares
#: with the values it was built from, or with a second build along another path.
VALUE_ATOL = 1e-12


def assert_selection(found: np.ndarray, values: np.ndarray, threshold: float, atol: float) -> None:
    """found (M,) int are the indices of values (N,) that are <= threshold, up to ties: no
    repeats, every index with values <= threshold - atol is found, none above threshold + atol."""
    found = np.asarray(found, dtype=np.int64)
    assert np.unique(found).size == found.size, "an index is found twice"
    clearly_in = np.flatnonzero(values <= threshold - atol)
    missing = np.setdiff1d(clearly_in, found)
    assert missing.size == 0, f"{missing.size} indices below {threshold} - {atol} not found: {missing[:10]}"
    extra = found[values[found] > threshold + atol]
    assert extra.size == 0, f"{extra.size} indices above {threshold} + {atol} found: {extra[:10]}"


def assert_k_smallest(
    found: np.ndarray, values: np.ndarray, k: int, atol: float, *, ordered: bool = False
) -> None:
    """found (k,) int are indices of k smallest of values (N,), up to ties: no repeats, and none
    of them exceeds any index left out by more than atol; ordered: found ascend, up to atol."""
    found = np.asarray(found, dtype=np.int64)
    distinct = np.unique(found).size
    assert found.size == k and distinct == k, f"{found.size} indices ({distinct} distinct), not {k}"
    rest = np.setdiff1d(np.arange(values.size), found)
    if rest.size:
        assert values[found].max() <= values[rest].min() + atol, (
            f"a point left out is nearer ({values[rest].min()!r}) than a found one ({values[found].max()!r})"
        )
    if ordered:
        assert np.all(np.diff(values[found]) >= -atol), "not in ascending order"
