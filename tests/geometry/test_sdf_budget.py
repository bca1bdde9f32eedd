"""Tests of per-link SDF resolutions within a grid budget (sipcc_drake.geometry.sdf_budget)."""

from __future__ import annotations

import numpy as np
import pytest

from sipcc_drake.errors import InputError
from sipcc_drake.geometry.sdf_budget import SdfBudget, grid_nodes, link_resolutions

FINGER = np.array([0.02, 0.02, 0.05])  # m
PELVIS = np.array([0.25, 0.2, 0.15])


def test_within_budget_every_link_keeps_the_requested_resolution():
    """A hand whose grids fit the budget is built at the requested 0.8 mm everywhere."""
    assert link_resolutions([FINGER] * 5, 8e-4, SdfBudget()) == [8e-4] * 5


def test_big_links_get_coarser_small_ones_keep_the_resolution():
    """Over budget, the pelvis is coarsened, the fingers stay at 0.8 mm, and the total fits."""
    budget = SdfBudget(max_total_nodes=2_000_000, max_link_nodes=None)
    extents = [PELVIS] + [FINGER] * 10
    resolutions = link_resolutions(extents, 8e-4, budget)
    assert resolutions[0] > 8e-4
    assert resolutions[1:] == [8e-4] * 10
    assert sum(grid_nodes(e, h) for e, h in zip(extents, resolutions)) <= budget.max_total_nodes
    # not needlessly coarse: 20 % finer on the pelvis would break the budget
    finer = [resolutions[0] / 1.2] + resolutions[1:]
    assert sum(grid_nodes(e, h) for e, h in zip(extents, finer)) > budget.max_total_nodes


def test_per_link_cap():
    """max_link_nodes bounds every single grid."""
    (h,) = link_resolutions([PELVIS], 8e-4, SdfBudget(max_total_nodes=None, max_link_nodes=100_000))
    assert grid_nodes(PELVIS, h) <= 100_000 < grid_nodes(PELVIS, h / 1.2)


def test_no_limits():
    """A budget without limits returns the requested resolution."""
    assert link_resolutions([PELVIS], 8e-4, SdfBudget(None, None)) == [8e-4]


@pytest.mark.parametrize("value", [0, -5, 2.5, True])
def test_bad_budget(value):
    """A budget that is not a whole number of nodes >= 8 is refused naming the field."""
    with pytest.raises(InputError, match="max_total_nodes"):
        SdfBudget(max_total_nodes=value)
