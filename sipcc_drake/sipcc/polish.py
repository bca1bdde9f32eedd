"""Force polishing: the best force field for a fixed x, found by a small convex QP.

For a fixed x and a linear aggregate s = s0 + B vec(Z) (the grasp: force and
torque balance), choosing the forces on the points already in contact is a
convex problem: minimise ||s||^2 (plus a small weight on the complementarity
gap) subject to Z >= 0 and the conic rows. The MPCC's forces come from an
iteration-limited nonconvex solve; when the contact set can hold the object,
this recovers the balanced forces exactly. It never changes x, only the forces
on points within ``support_distance`` of contact.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram, Solve

from sipcc_drake.sipcc.problem import SipccProblem

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class PolishedForces:
    """Z: (N, r) the polished forces (zero off the support). success: the QP solved."""

    Z: np.ndarray
    success: bool
    balance_residual: float


def polish_forces(
    problem: SipccProblem,
    Y: np.ndarray,
    g: np.ndarray,
    Z: np.ndarray,
    support_distance: float,
    gap_weight: float,
) -> PolishedForces:
    """Best forces at the points with g <= support_distance for the fixed configuration.

    Y: (N, p) index points, g: (N,) their g at the fixed x, Z: (N, r) the current forces (the
    warm start). Needs ``problem.aggregate_is_linear``.
    """
    N, r = Z.shape
    support = np.flatnonzero(np.asarray(g) <= support_distance)
    if not problem.aggregate_is_linear or support.size == 0 or r == 0:
        return PolishedForces(Z, False, float("nan"))
    Ys = Y[support]
    s0, B = problem.aggregate_linear(Ys)
    B = B.toarray() if sp.issparse(B) else np.asarray(B, dtype=float)
    s0 = np.asarray(s0, dtype=float).ravel()
    M = len(support)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(M * r, "z")
    prog.AddBoundingBoxConstraint(0.0, np.inf, z)
    A = np.asarray(problem.conic_matrix(Ys), dtype=float)
    if A.ndim == 3 and A.shape[1]:
        blocks = sp.block_diag([A[i] for i in range(M)], format="csc")
        prog.AddLinearConstraint(blocks, np.zeros(blocks.shape[0]), np.full(blocks.shape[0], np.inf), z)
    # ||s0 + B z||^2 = z^T (B^T B) z + 2 s0^T B z + s0^T s0, as 0.5 z^T Q z + b^T z + c.
    Q = 2.0 * B.T @ B + 1e-9 * np.eye(M * r)
    b = 2.0 * B.T @ s0
    normal = np.zeros((M, r))
    normal[:, problem.normal_force_index] = gap_weight * np.abs(np.asarray(g)[support])
    prog.AddQuadraticCost(Q, b + normal.ravel(), float(s0 @ s0), z, is_convex=True)
    prog.SetInitialGuess(z, np.maximum(Z[support].ravel(), 0.0))
    result = Solve(prog)
    if not result.is_success():
        logger.debug("force polish QP failed: %s", result.get_solution_result())
        return PolishedForces(Z, False, float("nan"))
    Z_new = np.zeros_like(Z)
    Z_new[support] = np.maximum(result.GetSolution(z).reshape(M, r), 0.0)
    residual = float(np.linalg.norm(s0 + B @ Z_new[support].ravel()))
    return PolishedForces(Z_new, True, residual)
