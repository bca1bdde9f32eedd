"""Whether a grasp's contacts can hold the robust grasp's disturbances at all (ours).

The staged robust solve (grasp/robust.py) starts from a plain grasp and moves it little. When the
plain grasp's contacts admit no force fields that balance every scenario, the robust stages have
to bring new links into contact, which a merit line search does not do: a link that is still
apart can carry no force, so no step toward it lowers the merit. The gripper's plain sphere grasp
from the close start is such a case: a palm-up cradle on the palm and finger b. Every force on a
sphere at its surface points through its centre except friction, and two contact patches give
friction no lever against a push across the plane through them and the centre; its best fields
leave 0.11-0.22 (L1 of N and N*m) of the -x, +y and -y pushes at 0.5 m g unbalanced, while its far-start grasp
(fingers a, b and c) balances all six.

The test: the object's cloud points within ``distance`` of each contact link at the grasp's pose
(at most ``max_per_link`` of them per link, spread over the patch) become index points, and the
force polish QP (sipcc/polish.py) finds the best robust force fields there at that fixed pose.
The grasp's contacts can hold the disturbances when every scenario's L1 residual is at most
``tolerance`` times the weight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sipcc_drake.sipcc.polish import polish_forces


@dataclass(frozen=True)
class ContactCapacity:
    """The best robust fields at a grasp's contacts.

    residuals: (S,) each scenario's L1 balance residual with them, N and N*m (gravity first).
    limit: the largest residual that counts as holding, N and N*m. num_points: index points used.
    """

    residuals: np.ndarray
    limit: float
    num_points: int

    @property
    def holds(self) -> bool:
        """Every scenario balanced to within limit."""
        return bool(self.residuals.size) and float(self.residuals.max()) <= self.limit

    def describe(self) -> dict:
        """Plain JSON values (a stage's ``capacity``)."""
        return {"holds": self.holds, "worst_residual": float(self.residuals.max()) if self.residuals.size
                else None, "limit": float(self.limit), "num_points": int(self.num_points),
                "residuals": [float(v) for v in self.residuals]}


def contact_capacity(problem, q: np.ndarray, distance: float, tolerance: float,
                     max_per_link: int = 8) -> ContactCapacity:
    """The best robust fields of ``problem`` (a RobustGraspProblem) at pose q (n,), over the cloud
    points within distance (m) of each contact link (max_per_link per link); tolerance: a
    fraction of the object's weight."""
    setup = problem.setup
    weight = setup.mass * float(np.linalg.norm(setup.gravity_W))
    limit = tolerance * weight
    Y = problem.violating_points(q, distance, max_per_link)
    unbalanced = np.full(problem.num_scenarios, np.inf)  # no contacts, or the QP failed
    if not len(Y):
        return ContactCapacity(unbalanced, limit, 0)
    g = problem.constraint_values(q, Y)
    polished = polish_forces(problem, Y, g, np.zeros((len(Y), problem.force_dim)), distance, 0.0, x=q)
    if not polished.success:
        return ContactCapacity(unbalanced, limit, len(Y))
    residuals = np.abs(problem.scenario_residuals(Y, polished.Z)).sum(axis=1)
    return ContactCapacity(residuals, limit, len(Y))
