"""The squeeze a robust grasp should be held with: the feed-forward field of the hold check.

The hold check (sipcc-hold) holds the hand at q with a stiff PD and adds feed-forward joint
torques J^T f that press with a contact force field f. A plain grasp's f is its one field, in
balance with gravity. A robust grasp has S fields (gravity alone, then each disturbance); which
one should the hand press with?

* Not a disturbance's own field: it balances gravity plus a push that is not there, so it would
  itself push the object away before any disturbance comes.
* Not the gravity field alone: it is the least force that holds the weight; a push then has to
  build all its extra normal force through the hand's stiffness, i.e. by moving the object.

Chosen: the gravity-balanced envelope. Among the force fields at the robust grasp's contacts that
are in friction-cone equilibrium with the weight alone, the one whose normal force at every
contact comes closest (least squares) to the largest normal force any scenario asks there:

    minimise   sum_i (z_N,i - max_j z_N,i^j)^2 + 1e-6 |z|^2
    subject to z_i in the friction pyramid,  [m g; 0] + B z = 0  (gravity balance).

The difference from the gravity field is a set of internal forces (zero net wrench): a squeeze
that preloads every contact a scenario needs to its needed normal force, so friction is there
before the push comes, while the object stays in equilibrium without a push. Where the contacts
admit no internal force (a cradle on opposing-free supports) it reduces to the gravity field.
The cost is convex: solved with Drake's QP solvers; if the QP fails or balances worse than the
gravity field, the gravity field is returned.

The hold check presses with it through joints held softer than a plain result's
(HoldSettings.squeeze_joint_stiffness): under the plain stiff PD (1e4 N*m/rad) the gripper's
feed-forward moved a joint by about 1e-5 rad and the settled contact forces with and without it
agreed to 0.01 N. Internal forces between two links of one finger cancel in that finger's
torques J^T f, so no joint hold reproduces those (README "Robust grasps").
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram, Solve

logger = logging.getLogger(__name__)

#: ridge on every force component: the minimiser unique among equally good fields
_RIDGE = 1e-6
#: N, the feed-forward may balance worse than the gravity field by at most this (else: the field)
_BALANCE_SLACK = 1e-6

RULE = "gravity_balanced_envelope"


def feed_forward_field(problem, Y: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """(N, r) the hold check's feed-forward field of a robust grasp (module docstring).

    problem: a RobustGraspProblem, or any problem with its scenario interface (num_scenarios,
    scenario_forces, field_aggregate, field_cone (m_h, r), field_dim, num_edges: the normal's
    column in a field); a plain GraspProblem's own field is returned. Y (N, p) index points, Z
    (N, S r) forces. Only points loaded in some scenario carry force.
    """
    Y = np.asarray(Y)
    fields = problem.scenario_forces(np.asarray(Z, dtype=float).reshape(len(Y), problem.force_dim))
    gravity = fields[0]
    if problem.num_scenarios == 1 or not len(Y):
        return gravity.copy()
    edges = problem.num_edges
    target = fields[:, :, edges].max(axis=0)  # (N,) the largest normal any scenario asks
    support = np.flatnonzero(target > 0.0)
    if not support.size:
        return gravity.copy()
    s0, B = problem.field_aggregate(Y[support])
    r = problem.field_dim
    M = len(support)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(M * r, "z")
    prog.AddBoundingBoxConstraint(0.0, np.inf, z)
    cone = np.asarray(problem.field_cone, dtype=float)  # (m_h, r) one field's conic rows
    rows = sp.block_diag([cone] * M, format="csc")
    prog.AddLinearConstraint(rows, np.zeros(rows.shape[0]), np.full(rows.shape[0], np.inf), z)
    prog.AddLinearEqualityConstraint(B, -s0, z)
    # sum_i (z_N,i - t_i)^2 + ridge |z|^2: a diagonal Hessian
    hessian = np.full(M * r, 2.0 * _RIDGE)
    linear = np.zeros((M, r))
    hessian.reshape(M, r)[:, edges] += 2.0
    linear[:, edges] = -2.0 * target[support]
    prog.AddQuadraticCost(np.diag(hessian), linear.ravel(), 0.0, z, is_convex=True)
    prog.SetInitialGuess(z, gravity[support].ravel())
    result = Solve(prog)
    if not result.is_success():
        logger.warning("feed-forward QP failed (%s): the gravity field is used", result.get_solution_result())
        return gravity.copy()
    out = np.zeros_like(gravity)
    out[support] = np.maximum(result.GetSolution(z).reshape(M, r), 0.0)
    # inside the cone exactly (the QP meets its rows to a tolerance only): the friction part of a
    # point scaled down along z(t) = normal + t * friction, as the force polish does
    at_one = out[support] @ cone.T  # (M, m_h)
    at_zero = out[support, edges][:, None] * cone[None, :, edges]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(at_one < 0.0, np.maximum(at_zero, 0.0) / (np.maximum(at_zero, 0.0) - at_one), 1.0)
    t = np.clip(t.min(axis=1), 0.0, 1.0)
    out[support, :edges] *= t[:, None]
    full_s0, full_B = problem.field_aggregate(Y)
    residual = np.abs(full_s0 + full_B @ out.ravel()).sum()
    gravity_residual = np.abs(full_s0 + full_B @ gravity.ravel()).sum()
    if residual > gravity_residual + _BALANCE_SLACK:
        logger.warning("feed-forward field balances worse (%.3g) than the gravity field (%.3g): "
                       "the gravity field is used", residual, gravity_residual)
        return gravity.copy()
    return out
