"""Per-link SDF resolutions within a memory and build-time budget (big robots).

The paper's 0.8 mm grid suits a hand: the gripper's five link meshes take 5.3 million nodes
(its palm alone 4.6 million). A whole humanoid at 0.8 mm would be about 107 million nodes
(the G1: 430 MB of float32 values and some 30 minutes of building at libigl's rate here,
~60,000-240,000 nodes/s on a loaded 2-core machine). link_resolutions keeps every link at the
requested resolution while the total fits the budget, and otherwise caps the nodes of the
largest links: each link gets the finest resolution, not finer than requested, at which its
grid has at most C nodes, with the cap C the largest that keeps the total within budget. Small
links (fingertips) keep the requested resolution; big ones (a pelvis, a torso) get coarser,
as the paper's humanoid used 4 mm.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.geometry.sdf import _grid_shape, default_margin
from sipcc_drake.memory import round_up


@dataclass(frozen=True)
class SdfBudget:
    """How many SDF grid nodes a robot's links may take together and each.

    max_total_nodes: nodes over all distinct link meshes (4 B each in memory; building runs at
    roughly 60,000-240,000 nodes/s here, so the default is 1.5-2 minutes of cold building at
    most). max_link_nodes: nodes of one link's grid. The defaults leave the built-in gripper at
    0.8 mm (5.3 M nodes in all, 4.6 M for the palm) unchanged; the humanoid's sidecar names its
    own 1 mm resolution, which grasp.case builds as given, like a resolution the user gives.
    None for either: no limit of that kind.
    """

    max_total_nodes: int | None = 6_000_000
    max_link_nodes: int | None = 5_000_000

    def __post_init__(self) -> None:
        for name in ("max_total_nodes", "max_link_nodes"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 8):
                raise InputError(f"SdfBudget.{name} must be a whole number >= 8 of grid nodes or None, "
                                 f"got {value!r}")


def grid_nodes(extents: np.ndarray, resolution: float) -> int:
    """Nodes of the SDF grid of a mesh with bounding-box extents (3,) m at resolution m (default margin)."""
    return int(np.prod(_grid_shape(np.asarray(extents, float), resolution, default_margin(resolution))))


def _resolution_for(extents: np.ndarray, requested: float, cap: float) -> float:
    """The finest resolution >= requested whose grid has at most cap nodes (2 significant digits up)."""
    if grid_nodes(extents, requested) <= cap:
        return requested
    lo, hi = requested, requested
    while grid_nodes(extents, hi) > cap:
        hi *= 2.0
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if grid_nodes(extents, mid) > cap:
            lo = mid
        else:
            hi = mid
    return max(requested, round_up(hi, 2))


def link_resolutions(extents: Sequence[np.ndarray], requested: float,
                     budget: SdfBudget | None = None) -> list[float]:
    """One resolution (m) per mesh of bounding-box extents (3,) m: requested where the budget allows.

    See the module docstring. budget None: SdfBudget(); a budget without limits returns the
    requested resolution for every mesh.
    """
    budget = SdfBudget() if budget is None else budget
    extents = [np.asarray(e, dtype=float) for e in extents]
    if not extents:
        return []
    nodes = [grid_nodes(e, requested) for e in extents]
    cap = float(max(nodes))
    if budget.max_link_nodes is not None:
        cap = min(cap, float(budget.max_link_nodes))

    def total(c: float) -> int:
        return sum(grid_nodes(e, _resolution_for(e, requested, c)) for e in extents)

    if budget.max_total_nodes is not None and total(cap) > budget.max_total_nodes:
        lo, hi = 8.0, cap  # total(lo) is tiny, total(hi) too big: bisect the cap in log space
        for _ in range(30):
            mid = math.sqrt(lo * hi)
            if total(mid) > budget.max_total_nodes:
                hi = mid
            else:
                lo = mid
        cap = lo
    return [_resolution_for(e, requested, cap) for e in extents]
