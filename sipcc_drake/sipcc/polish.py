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
    """Z: (N, r) the polished forces (zero off the support). success: the QP solved.
    balance_residual: ||s||_1 with them (the success test's norm)."""

    Z: np.ndarray
    success: bool
    balance_residual: float


def _into_cones(A: np.ndarray, Z: np.ndarray, normal: int | tuple[int, ...]) -> np.ndarray:
    """Z with each point's non-normal components scaled just enough that A_i z_i >= 0 exactly.

    The QP solver meets the conic rows to its tolerance only (1e-9 N of friction with mu = 0 is
    still friction). A pure normal force is inside every cone, so along z(t) = normal part + t *
    the rest each row is linear in t and nonnegative at t = 0; the largest feasible t <= 1 is kept.
    normal: the normal column, or every normal column of a multi-field problem.
    """
    if A.ndim != 3 or not A.shape[1]:
        return Z
    rows = np.einsum("iar,ir->ia", A, Z)  # (M, m_h) at t = 1
    if isinstance(normal, tuple):
        normal = list(normal)
        at_zero = np.einsum("iar,ir->ia", A[:, :, normal], Z[:, normal])  # at t = 0
    else:
        at_zero = A[:, :, normal] * Z[:, normal][:, None]  # at t = 0
    bad = rows < 0.0
    if not np.any(bad):
        return Z
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(bad, np.maximum(at_zero, 0.0) / (np.maximum(at_zero, 0.0) - rows), 1.0)
    # 1e-9 inside the boundary, so that rounding cannot leave a row at -1e-17
    t = np.clip(t.min(axis=1), 0.0, 1.0)
    t[np.any(bad, axis=1)] *= 1.0 - 1e-9
    out = Z * t[:, None]
    out[:, normal] = Z[:, normal]
    return out


def polish_forces(
    problem: SipccProblem,
    Y: np.ndarray,
    g: np.ndarray,
    Z: np.ndarray,
    support_distance: float,
    gap_weight: float,
    x: np.ndarray | None = None,
) -> PolishedForces:
    """Best forces at the points with g <= support_distance for the fixed configuration.

    Y: (N, p) index points, g: (N,) their g at the fixed x, Z: (N, r) the current forces (the
    warm start). x: the fixed configuration; when given, points with a load-gated row h > 0 there
    (SipccProblem.gated_rows) get no force either. Needs ``problem.aggregate_is_linear``.
    """
    N, r = Z.shape
    allowed = np.asarray(g) <= support_distance
    if x is not None and N and r:
        rows = np.asarray(problem.gated_row_points(Y), dtype=np.int64)
        if rows.size:
            allowed[rows[np.asarray(problem.gated_rows_values(x, Y), dtype=float) > 0.0]] = False
    support = np.flatnonzero(allowed)
    if not problem.aggregate_is_linear or support.size == 0 or r == 0:
        return PolishedForces(Z, False, float("nan"))
    Ys = Y[support]
    s0, B = problem.aggregate_linear(Ys)
    B = B.toarray() if sp.issparse(B) else np.asarray(B, dtype=float)
    s0 = np.asarray(s0, dtype=float).ravel()
    M, m = len(support), len(s0)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(M * r, "z")
    prog.AddBoundingBoxConstraint(0.0, np.inf, z)
    A = np.asarray(problem.conic_matrix(Ys), dtype=float)
    if A.ndim == 3 and A.shape[1]:
        blocks = sp.block_diag([A[i] for i in range(M)], format="csc")
        prog.AddLinearConstraint(blocks, np.zeros(blocks.shape[0]), np.full(blocks.shape[0], np.inf), z)
    # ||s||^2 with s = s0 + B z as m extra variables: the Hessian stays diagonal. Written as
    # z^T (B^T B) z it is a dense (M r)^2 matrix, and the QP is many times slower
    # (figures: benchmarks/baselines/README.md).
    s = prog.NewContinuousVariables(m, "s")
    prog.AddLinearEqualityConstraint(np.hstack([B, -np.eye(m)]), -s0, np.concatenate([z, s]))
    prog.AddQuadraticCost(2.0 * np.eye(m), np.zeros(m), 0.0, s, is_convex=True)
    normal = np.zeros((M, r))
    columns = problem.normal_force_columns()
    normal[:, list(columns)] = gap_weight * np.abs(np.asarray(g)[support])[:, None]
    # a 1e-9 ridge keeps the minimiser unique among the many balanced force fields
    prog.AddQuadraticCost(1e-9 * np.eye(M * r), normal.ravel(), 0.0, z, is_convex=True)
    prog.SetInitialGuess(z, np.maximum(Z[support].ravel(), 0.0))
    result = Solve(prog)
    if not result.is_success():
        logger.debug("force polish QP failed: %s", result.get_solution_result())
        return PolishedForces(Z, False, float("nan"))
    Z_new = np.zeros_like(Z)
    Z_new[support] = _into_cones(
        A, np.maximum(result.GetSolution(z).reshape(M, r), 0.0),
        problem.normal_force_index if len(columns) == 1 else columns,
    )
    residual = float(np.abs(s0 + B @ Z_new[support].ravel()).sum())
    return PolishedForces(Z_new, True, residual)
