"""build_grasp_setup keeps link SDFs within a grid budget, coarsening the biggest links only."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from sipcc_drake.geometry.sdf_budget import SdfBudget
from sipcc_drake.grasp.settings import DiscretizationSettings, GraspSettings
from sipcc_drake.grasp.setup import build_grasp_setup
from sipcc_drake.models import resolve_object, resolve_robot

COARSE = GraspSettings(discretization=DiscretizationSettings(cloud_res=5e-3, sdf_res=3e-3))


def _setup(budget):
    return build_grasp_setup(resolve_robot("gripper"), resolve_object("sphere"),
                             RigidTransform([0.0, 0.0, 0.5]), COARSE, sdf_budget=budget)


def test_default_budget_keeps_the_gripper_at_its_resolution():
    """The gripper fits the default budget: every link SDF at the requested 3 mm."""
    setup = _setup(None)
    assert setup.sdf_resolutions == [3e-3] * setup.num_links
    assert all(sdf.spacing == 3e-3 for sdf in setup.sdfs)


def test_tight_budget_coarsens_the_palm_and_keeps_the_phalanges(caplog):
    """Under a budget the palm cannot meet at 3 mm, the palm's grid gets coarser, the finger links'
    stay at 3 mm, the total stays within budget, and one warning says so."""
    distinct = {}
    plain = _setup(None)
    for name, sdf in zip(plain.link_names, plain.sdfs):
        distinct.setdefault(id(sdf), (name, int(np.prod(sdf.shape))))
    palm_nodes = next(n for name, n in distinct.values() if name == "palm")
    budget = SdfBudget(max_total_nodes=sum(n for _, n in distinct.values()) - palm_nodes // 2,
                       max_link_nodes=None)
    setup = _setup(budget)
    by_name = dict(zip(setup.link_names, setup.sdf_resolutions))
    assert by_name["palm"] > 3e-3
    assert [h for name, h in by_name.items() if name != "palm"] == [3e-3] * (len(by_name) - 1)
    total = sum(int(np.prod(sdf.shape)) for sdf in {id(s): s for s in setup.sdfs}.values())
    assert total <= budget.max_total_nodes
    assert any("coarser than" in r.getMessage() for r in caplog.records)
