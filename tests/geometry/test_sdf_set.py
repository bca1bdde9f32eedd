"""Tests of sipcc_drake.geometry.sdf_set: packed fields give their SignedDistanceFields' values.

The packed evaluation is separate code (the fields' constants gathered per point), so it is held
to the per-field one within DISTANCE_ATOL and GRADIENT_ATOL (tests/tolerances.py), not bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_helpers import MESHES
from tolerances import DISTANCE_ATOL, GRADIENT_ATOL

from sipcc_drake.errors import InputError
from sipcc_drake.geometry import SignedDistanceField, SignedDistanceFieldSet


@pytest.fixture(scope="module")
def fields():
    """Three fields of different shapes, resolutions and margins (capsule, box, ring)."""
    return [
        SignedDistanceField.from_mesh(MESHES["capsule"](), 2e-3),
        SignedDistanceField.from_mesh(MESHES["box"](), 1.5e-3, margin=4e-3),
        SignedDistanceField.from_mesh(MESHES["ring"](), 2.5e-3),
    ]


def mixed_points(fields, n, seed):
    """(field_index (n,), p (n, 3)): points inside, on the border of and far outside each grid."""
    rng = np.random.default_rng(seed)
    index = rng.integers(0, len(fields), n)
    p = np.empty((n, 3))
    for i, f in enumerate(fields):
        sel = np.flatnonzero(index == i)
        centre, half = 0.5 * (f.lower + f.upper), 0.5 * (f.upper - f.lower)
        scale = rng.choice([0.5, 1.0, 1.3, 4.0], size=(sel.size, 1))  # inside .. far outside
        p[sel] = centre + scale * rng.uniform(-half, half, size=(sel.size, 3))
    # some points exactly on grid faces and nodes
    p[:5] = fields[index[0]].lower
    index[:5] = index[0]
    return index, p


def test_values_and_gradients_equal_per_field(fields):
    """distance and distance_and_gradient equal each field's own evaluation (to rounding), on and
    off the grid."""
    field_set = SignedDistanceFieldSet(fields)
    index, p = mixed_points(fields, 3000, seed=0)
    d, g = field_set.distance_and_gradient(index, p)
    np.testing.assert_allclose(field_set.distance(index, p), d, rtol=0, atol=DISTANCE_ATOL)
    off_grid = 0
    for i, f in enumerate(fields):
        sel = np.flatnonzero(index == i)
        d_ref, g_ref = f.distance_and_gradient(p[sel])
        np.testing.assert_allclose(d[sel], d_ref, rtol=0, atol=DISTANCE_ATOL)
        np.testing.assert_allclose(g[sel], g_ref, rtol=0, atol=GRADIENT_ATOL)
        off_grid += np.sum(np.any((p[sel] < f.lower) | (p[sel] > f.upper), axis=1))
    assert off_grid > 500 and (d < 0).sum() > 100


def test_small_and_large_batches(fields):
    """Single points, a scalar field index and batches past the query block size give the same values."""
    field_set = SignedDistanceFieldSet(fields)
    index, p = mixed_points(fields, 9000, seed=1)  # > one 8192-point block
    d = field_set.distance(index, p)
    for k in (0, 17, 8191, 8500):
        assert abs(field_set.distance(index[k : k + 1], p[k : k + 1])[0] - d[k]) <= DISTANCE_ATOL
    np.testing.assert_allclose(
        field_set.distance(2, p[:50]), fields[2].distance(p[:50]), rtol=0, atol=DISTANCE_ATOL
    )
    assert field_set.distance(np.zeros(0, int), np.zeros((0, 3))).shape == (0,)


def test_layout(fields):
    """The packed values hold every field's values at its offset."""
    field_set = SignedDistanceFieldSet(fields)
    assert len(field_set) == 3 and field_set.nbytes == sum(f.nbytes for f in fields)
    for f, start in zip(fields, field_set.offsets):
        np.testing.assert_array_equal(field_set.values[start : start + f.values.size], f.values)


def test_bad_inputs(fields):
    """An empty field list, a non-field, a wrong index count and an out-of-range index raise InputError."""
    with pytest.raises(InputError, match="empty"):
        SignedDistanceFieldSet([])
    with pytest.raises(InputError, match="fields\\[1\\]"):
        SignedDistanceFieldSet([fields[0], "box"])
    field_set = SignedDistanceFieldSet(fields)
    with pytest.raises(InputError, match="entries for"):
        field_set.distance([0, 1], np.zeros((3, 3)))
    with pytest.raises(InputError, match="\\[0, 3\\)"):
        field_set.distance([0, 3], np.zeros((2, 3)))


def test_query_constants_give_the_same_values(fields):
    """Values and gradients with precomputed query constants equal those without, in and past one block."""
    field_set = SignedDistanceFieldSet(fields)
    for n, seed in ((40, 2), (9000, 3)):
        index, p = mixed_points(fields, n, seed=seed)
        constants = field_set.query_constants(index)
        d, g = field_set.distance_and_gradient(index, p)
        d_c, g_c = field_set.distance_and_gradient(index, p, constants=constants)
        np.testing.assert_allclose(d_c, d, rtol=0, atol=DISTANCE_ATOL)
        np.testing.assert_allclose(g_c, g, rtol=0, atol=GRADIENT_ATOL)
        d_only = field_set.distance(index, p, constants=constants)
        np.testing.assert_allclose(d_only, d, rtol=0, atol=DISTANCE_ATOL)
    with pytest.raises(InputError, match="constants are for 9000 points"):
        field_set.distance(index[:3], p[:3], constants=constants)
    with pytest.raises(InputError, match="\\[0, 3\\)"):
        field_set.query_constants([0, 3])
