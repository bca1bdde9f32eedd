"""The instantiated MPCC of one outer iteration (paper problem (3), relaxed as in Sec. III.C).

Variables x (n,) and Z (N, r). Constraints: bounds on x (optionally a box around x_k); Z >= 0;
the conic rows A_i z_i >= 0 as one sparse linear constraint; the aggregate equality s = 0
(SipccProblem.aggregate; linear when the problem says so, else one custom evaluator);
g(x, y_i) >= 0 and g(x, y_i) * z_i[normal] <= tau as one evaluator of 2N rows over
[x, Z[:, normal]]; the problem's load-gated rows load_i * h_k(x) <= tau (SipccProblem.gated_rows)
as one more; the problem's extra constraints on x. Objective: one custom cost with its
gradient. The evaluators are in evaluators.py; solve.py solves the
program with SNOPT or Ipopt.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc.mpcc.evaluators import (
    AggregateEvaluator,
    ApproachEvaluator,
    ContactEvaluator,
    EvaluatorCounter,
    GatedRowsEvaluator,
    ObjectiveEvaluator,
)
from sipcc_drake.sipcc.problem import SipccProblem
from sipcc_drake.sipcc.settings import MpccSettings

#: up to this many index points the conic rows are handed to Drake as a dense block diagonal.
_DENSE_CONIC_MAX_POINTS = 8


@dataclass
class MpccProgram:
    """An inspectable instantiated MPCC (problem (3)) around the iterate (x_k, Z_k).

    prog: the Drake MathematicalProgram. x_vars: (n,) and Z_vars: (N, r) its decision variables.
    bindings: name -> Binding (or list of bindings for "extra"); names among "x_bounds",
    "z_bounds", "conic", "aggregate", "contact", "gated", "objective", "extra", "guards", "approach".
    contact_evaluator: the Python evaluator behind bindings["contact"] (None when N = 0).
    """

    prog: MathematicalProgram
    x_vars: np.ndarray
    Z_vars: np.ndarray
    bindings: dict[str, Any]
    problem: SipccProblem
    Y: np.ndarray
    x_k: np.ndarray
    Z_k: np.ndarray
    tau: float
    major_iterations: int
    contact_evaluator: ContactEvaluator | None = None
    aggregate_evaluator: AggregateEvaluator | None = None
    counter: EvaluatorCounter = field(default_factory=EvaluatorCounter)
    #: (M, p) the guard points of the "guards" binding (M = 0: none).
    guards: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    #: the evaluator of the "approach" cost (None: no approach cost).
    approach_evaluator: ApproachEvaluator | None = None
    #: (K,) the rows of Y with a load-gated row (SipccProblem.gated_row_points) and (N, m_h, r) the
    #: conic matrix, as built: a problem may change them over a solve (then the program is rebuilt)
    gated_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    conic: np.ndarray | None = None


def _x_box(problem: SipccProblem, x_k: np.ndarray, settings: MpccSettings) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of x in the MPCC: the problem's, intersected with the trust box around x_k."""
    lb, ub = (np.asarray(b, dtype=float).ravel() for b in problem.variable_bounds())
    radius = settings.trust_region
    if radius is not None:
        centre = np.clip(x_k, lb, ub)
        lb = np.maximum(lb, centre - radius)
        ub = np.minimum(ub, centre + radius)
    return lb, ub


def _add_distance_rows(prog: MathematicalProgram, evaluator: ContactEvaluator, lower: np.ndarray,
                       upper: np.ndarray, variables: np.ndarray, name: str):
    """prog.AddConstraint of a ContactEvaluator, with its gradient sparsity pattern declared."""
    binding = prog.AddConstraint(evaluator, lower, upper, variables, name)
    pattern = evaluator.sparsity_pattern()
    if pattern is not None:
        binding.evaluator().SetGradientSparsityPattern(pattern)
    return binding


def build_mpcc(
    problem: SipccProblem,
    x_k: np.ndarray,
    Y: np.ndarray,
    Z_k: np.ndarray,
    tau: float,
    settings: MpccSettings,
    *,
    major_iterations: int | None = None,
    complementarity_weight: float | None = None,
    guards: np.ndarray | None = None,
    approach_weight: float | None = None,
) -> MpccProgram:
    """Instantiate problem (3) at the index set Y (N, p), warm-started from x_k (n,), Z_k (N, r).

    tau: the complementarity relaxation g_i * z_i[normal] <= tau. major_iterations: the solver's
    major-iteration limit for this build (default settings.major_iterations_initial).
    guards: (M, p) points where g >= 0 holds too, with no force (SipccProblem.guard_points).
    approach_weight: with index points, the objective gains approach_weight * sum_i g(x, y_i)
    (parts/contact_approach.py); None = no such term.
    """
    n, r = problem.num_variables, problem.force_dim
    x_k = np.asarray(x_k, dtype=float).ravel()
    Y = np.asarray(Y, dtype=float).reshape(-1, problem.index_dim)
    N = len(Y)
    Z_k = np.asarray(Z_k, dtype=float).reshape(N, r)
    if x_k.shape != (n,):
        raise InputError(f"build_mpcc: x_k has shape {x_k.shape}; expected ({n},)")

    prog = MathematicalProgram()
    x_vars = prog.NewContinuousVariables(n, "x")
    Z_vars = prog.NewContinuousVariables(N, r, "z") if N * r else np.empty((N, r), dtype=object)
    counter = EvaluatorCounter()
    bindings: dict[str, Any] = {}

    # the bounds, tau, the complementarity weight and the warm start are set by _recentre below
    bindings["x_bounds"] = prog.AddBoundingBoxConstraint(-np.inf, np.inf, x_vars)

    z_flat = Z_vars.ravel()
    conic = None
    if N * r:
        bindings["z_bounds"] = prog.AddBoundingBoxConstraint(0.0, np.inf, z_flat)
        A = np.asarray(problem.conic_matrix(Y), dtype=float)
        conic = A
        m_h = A.shape[1] if A.ndim == 3 else 0
        if m_h:
            # Block diagonal, built column by column: column i*r + b holds A[i, :, b] in rows i*m_h + a.
            if N <= _DENSE_CONIC_MAX_POINTS:  # scipy's sparse constructor costs more than it saves
                A_block = np.zeros((N, m_h, N, r))
                A_block[np.arange(N), :, np.arange(N), :] = A
                A_block = A_block.reshape(N * m_h, N * r)
            else:
                rows = (np.arange(N)[:, None, None] * m_h + np.arange(m_h)[None, None, :]).repeat(r, axis=1)
                A_block = sp.csc_matrix(
                    (A.transpose(0, 2, 1).ravel(), rows.ravel(), np.arange(0, N * r * m_h + 1, m_h)),
                    shape=(N * m_h, N * r),
                )
            bindings["conic"] = prog.AddLinearConstraint(
                A_block, np.zeros(N * m_h), np.full(N * m_h, np.inf), z_flat
            )

    aggregate_evaluator = None
    if problem.num_aggregate:
        m = problem.num_aggregate
        elastic = settings.aggregate_elastic_weight is not None
        if elastic:
            # s + slack_plus - slack_minus = 0 with a weighted L1 cost on the slacks: the MPCC stays
            # feasible while the index set cannot balance yet, and x still moves toward contact.
            slack = prog.NewContinuousVariables(2 * m, "balance_slack")
            bindings["aggregate_slack_bounds"] = prog.AddBoundingBoxConstraint(0.0, np.inf, slack)
            bindings["aggregate_slack_cost"] = prog.AddLinearCost(
                np.full(2 * m, float(settings.aggregate_elastic_weight)), 0.0, slack
            )
            slack_matrix = np.hstack([np.eye(m), -np.eye(m)])
        if problem.aggregate_is_linear:
            s0, B = problem.aggregate_linear(Y) if N * r else (
                np.asarray(problem.aggregate(x_k, Y, Z_k)[0], dtype=float), np.zeros((m, 0)))
            B = B.toarray() if sp.issparse(B) else np.asarray(B, dtype=float)
            s0 = np.asarray(s0, dtype=float).ravel()
            if elastic:
                bindings["aggregate"] = prog.AddLinearEqualityConstraint(
                    np.hstack([B, slack_matrix]), -s0, np.concatenate([z_flat, slack])
                )
            elif N * r:
                bindings["aggregate"] = prog.AddLinearEqualityConstraint(B, -s0, z_flat)
        else:
            aggregate_evaluator = AggregateEvaluator(problem, Y, counter)
            zeros = np.zeros(m)
            agg_vars = np.concatenate([x_vars, z_flat])
            if elastic:
                aggregate_evaluator.slack_matrix = slack_matrix
                agg_vars = np.concatenate([agg_vars, slack])
            bindings["aggregate"] = prog.AddConstraint(
                aggregate_evaluator, zeros, zeros, agg_vars, "aggregate"
            )

    contact_evaluator = None
    if N:
        with_forces = r > 0
        contact_evaluator = ContactEvaluator(problem, Y, with_forces, counter)
        if with_forces:
            lower = np.concatenate([np.zeros(N), np.full(N, -np.inf)])
            upper = np.full(2 * N, np.inf)
            contact_vars = np.concatenate([x_vars, Z_vars[:, list(problem.normal_force_columns())].ravel()])
        else:
            lower, upper, contact_vars = np.zeros(N), np.full(N, np.inf), x_vars
        if with_forces and complementarity_weight is not None:
            # Elastic complementarity: g_i z_i - sigma_i <= tau, sigma_i >= 0, cost rho * sum(sigma).
            sigma = prog.NewContinuousVariables(N, "complementarity_slack")
            bindings["complementarity_slack_bounds"] = prog.AddBoundingBoxConstraint(0.0, np.inf, sigma)
            bindings["complementarity_slack_cost"] = prog.AddLinearCost(np.zeros(N), 0.0, sigma)
            contact_evaluator.elastic = True
            contact_vars = np.concatenate([contact_vars, sigma])
        bindings["contact"] = _add_distance_rows(
            prog, contact_evaluator, lower, upper, contact_vars, "contact"
        )

    gated_rows = np.asarray(problem.gated_row_points(Y), dtype=np.int64) if N and r else np.zeros(0, np.int64)
    if gated_rows.size:
        gated_loads = Z_vars[gated_rows][:, list(problem.normal_force_columns())]
        gated_vars = np.concatenate([x_vars, gated_loads.ravel()])
        bindings["gated"] = _add_distance_rows(
            prog, GatedRowsEvaluator(problem, Y, gated_rows, counter), np.full(gated_rows.size, -np.inf),
            np.full(gated_rows.size, float(tau)), gated_vars, "gated",
        )

    closed_form = problem.objective_closed_form(Y)
    if closed_form is None:
        bindings["objective"] = prog.AddCost(
            ObjectiveEvaluator(problem, Y, counter), np.concatenate([x_vars, z_flat])
        )
    else:
        Q, b, c, w = closed_form
        bindings["objective"] = prog.AddQuadraticCost(
            np.asarray(Q, dtype=float), np.asarray(b, dtype=float).ravel(), float(c), x_vars
        )
        w = np.asarray(w, dtype=float).ravel()
        used = np.flatnonzero(w)
        if used.size:
            bindings["objective_forces"] = prog.AddLinearCost(w[used], 0.0, z_flat[used])
    bindings["extra"] = list(problem.add_extra_constraints(prog, x_vars))
    guards = np.zeros((0, problem.index_dim)) if guards is None else (
        np.asarray(guards, dtype=float).reshape(-1, problem.index_dim))
    if len(guards):
        # bound to x alone: a guard row costs one value and one Jacobian row per call
        bindings["guards"] = _add_distance_rows(
            prog, ContactEvaluator(problem, guards, False, counter),
            np.zeros(len(guards)), np.full(len(guards), np.inf), x_vars, "guards",
        )

    approach_evaluator = None
    if approach_weight is not None and N:
        approach_evaluator = ApproachEvaluator(problem, Y, approach_weight, counter)
        bindings["approach"] = prog.AddCost(approach_evaluator, x_vars)

    mpcc = MpccProgram(
        prog=prog,
        x_vars=x_vars,
        Z_vars=Z_vars,
        bindings=bindings,
        problem=problem,
        Y=Y,
        x_k=x_k,
        Z_k=Z_k,
        tau=float(tau),
        major_iterations=int(major_iterations or settings.major_iterations_initial),
        contact_evaluator=contact_evaluator,
        aggregate_evaluator=aggregate_evaluator,
        counter=counter,
        guards=guards,
        approach_evaluator=approach_evaluator,
        gated_rows=gated_rows,
        conic=conic,
    )
    _recentre(mpcc, x_k, Z_k, tau, settings, major_iterations, complementarity_weight)
    return mpcc


def _recentre(
    mpcc: MpccProgram,
    x_k: np.ndarray,
    Z_k: np.ndarray,
    tau: float,
    settings: MpccSettings,
    major_iterations: int | None,
    complementarity_weight: float | None,
) -> None:
    """Set what depends on the iterate: the x box, tau, the complementarity weight, the
    major-iteration limit and the warm start (a fresh build and a re-centred one alike)."""
    x_k = np.asarray(x_k, dtype=float).ravel()
    Z_k = np.asarray(Z_k, dtype=float).reshape(mpcc.Z_vars.shape)
    lb, ub = _x_box(mpcc.problem, x_k, settings)
    mpcc.bindings["x_bounds"].evaluator().set_bounds(lb, ub)
    N = len(mpcc.Y)
    if mpcc.contact_evaluator is not None and mpcc.contact_evaluator.with_forces:
        mpcc.bindings["contact"].evaluator().UpdateUpperBound(
            np.concatenate([np.full(N, np.inf), np.full(N, float(tau))])
        )
    if "gated" in mpcc.bindings:
        K = mpcc.bindings["gated"].evaluator().num_constraints()
        mpcc.bindings["gated"].evaluator().UpdateUpperBound(np.full(K, float(tau)))
    if "complementarity_slack_cost" in mpcc.bindings:
        mpcc.bindings["complementarity_slack_cost"].evaluator().UpdateCoefficients(
            np.full(N, float(complementarity_weight))
        )
    mpcc.prog.SetInitialGuess(mpcc.x_vars, x_k)
    if Z_k.size:
        mpcc.prog.SetInitialGuess(mpcc.Z_vars.ravel(), np.maximum(Z_k.ravel(), 0.0))
    mpcc.x_k, mpcc.Z_k, mpcc.tau = x_k, Z_k, float(tau)
    mpcc.major_iterations = int(major_iterations or settings.major_iterations_initial)


def _same_rows(mpcc: MpccProgram) -> bool:
    """Whether the problem still gives mpcc's index set the load-gated rows and conic rows it was
    built with (a problem may add them during a solve, e.g. once its success test asks for them)."""
    problem, Y = mpcc.problem, mpcc.Y
    N, r = len(Y), problem.force_dim
    rows = np.asarray(problem.gated_row_points(Y), dtype=np.int64) if N and r else np.zeros(0, np.int64)
    if not np.array_equal(rows, mpcc.gated_rows):
        return False
    if mpcc.conic is None:
        return True
    return bool(np.array_equal(np.asarray(problem.conic_matrix(Y), dtype=float), mpcc.conic))


def rewarm_mpcc(
    mpcc: MpccProgram,
    x_k: np.ndarray,
    Z_k: np.ndarray,
    tau: float,
    settings: MpccSettings,
    *,
    major_iterations: int | None = None,
    complementarity_weight: float | None = None,
    approach_weight: float | None = None,
) -> bool:
    """Re-centre mpcc in place on a new iterate (x_k, Z_k) over the same index set.

    What build_mpcc derives from Y alone (the conic rows, the aggregate, the evaluators, the
    objective) stays; the x box, tau, the complementarity weight, the major-iteration limit and
    the warm start are set as a fresh build with these arguments would set them, so the solve
    is the same. Returns False (mpcc untouched) when the program's structure would differ: the
    elastic complementarity or the approach cost switched on or off, or the problem's load-gated
    or conic rows for Y changed.
    """
    elastic = "complementarity_slack_cost" in mpcc.bindings
    if elastic != (complementarity_weight is not None and mpcc.contact_evaluator is not None
                   and mpcc.contact_evaluator.with_forces):
        return False
    if (mpcc.approach_evaluator is not None) != (approach_weight is not None and len(mpcc.Y) > 0):
        return False
    if not _same_rows(mpcc):
        return False
    if mpcc.approach_evaluator is not None:
        mpcc.approach_evaluator.weight = float(approach_weight)
    _recentre(mpcc, x_k, Z_k, tau, settings, major_iterations, complementarity_weight)
    return True


def prepare_mpcc(
    previous: MpccProgram | None,
    problem: SipccProblem,
    x_k: np.ndarray,
    Y: np.ndarray,
    Z_k: np.ndarray,
    tau: float,
    settings: MpccSettings,
    *,
    major_iterations: int | None = None,
    complementarity_weight: float | None = None,
    guards: np.ndarray | None = None,
    approach_weight: float | None = None,
) -> MpccProgram:
    """The MPCC of this outer iteration: the previous one re-centred when its index set and guards
    are unchanged and its structure allows (rewarm_mpcc), else a fresh build_mpcc."""
    guards = np.zeros((0, problem.index_dim)) if guards is None else guards
    same_set = (previous is not None and np.array_equal(previous.Y, Y)
                and np.array_equal(previous.guards, guards))
    if same_set and rewarm_mpcc(
        previous, x_k, Z_k, tau, settings, major_iterations=major_iterations,
        complementarity_weight=complementarity_weight, approach_weight=approach_weight,
    ):
        return previous
    return build_mpcc(
        problem, x_k, Y, Z_k, tau, settings, major_iterations=major_iterations,
        complementarity_weight=complementarity_weight, guards=guards, approach_weight=approach_weight,
    )
