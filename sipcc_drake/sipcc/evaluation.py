"""Fresh evaluation of a SIPCC iterate: constraint values, the violation vector v and the merit.

Everything here recomputes from the problem's own functions at the given (x, Y, Z); nothing is
taken from the inner solver. The outer loop's line search, its termination test and the final
result all go through :func:`evaluate_point`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.solvers import MathematicalProgram

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc.problem import SipccProblem
from sipcc_drake.sipcc.settings import MeritWeights


class ExtraConstraints:
    """The problem's extra constraints on x, added once to a private program to be evaluated.

    Violations are measured through the bindings against their bounds:
    ``max(lb - c(x), 0) + max(c(x) - ub, 0)`` per row.
    """

    def __init__(self, problem: SipccProblem) -> None:
        self._prog = MathematicalProgram()
        x_vars = self._prog.NewContinuousVariables(problem.num_variables, "x")
        bindings = problem.add_extra_constraints(self._prog, x_vars)
        self._items = []
        for binding in bindings:
            indices = np.asarray(self._prog.FindDecisionVariableIndices(binding.variables()), dtype=int)
            if indices.size and indices.max() >= problem.num_variables:
                raise InputError(
                    "SipccProblem.add_extra_constraints: a binding uses variables other than x_vars; "
                    "extra constraints must be on x alone"
                )
            evaluator = binding.evaluator()
            self._items.append((evaluator, indices, evaluator.lower_bound(), evaluator.upper_bound()))
        self.num_rows = int(sum(len(lb) for _, _, lb, _ in self._items))

    def violations(self, x: np.ndarray) -> np.ndarray:
        """(E,) non-negative violation of every extra-constraint row at x."""
        if not self._items:
            return np.zeros(0)
        out = []
        for evaluator, indices, lb, ub in self._items:
            values = np.asarray(evaluator.Eval(x[indices]), dtype=float).ravel()
            with np.errstate(invalid="ignore"):
                viol = np.maximum(lb - values, 0.0) + np.maximum(values - ub, 0.0)
            out.append(np.nan_to_num(viol, nan=np.inf))
        return np.concatenate(out)


@dataclass
class PointEvaluation:
    """Everything measured at one iterate (x, Y, Z).

    g: (N,) g(x, y_i). g_star, Y_star: per-group minima of g over the whole domain and their
    index points. conic: (N * m_h,) A_i z_i. gated: (K,) load-gated rows. s: (m,) the aggregate
    residual. extra: (E,) extra violations. f: objective; df_dx (n,), df_dZ (N*r,) its gradient
    (None unless asked for).
    """

    x: np.ndarray
    Y: np.ndarray
    Z: np.ndarray
    g: np.ndarray
    g_star: np.ndarray
    Y_star: np.ndarray
    conic: np.ndarray
    s: np.ndarray
    extra: np.ndarray
    f: float
    df_dx: np.ndarray | None = None
    df_dZ: np.ndarray | None = None
    #: (K,) the load-gated rows load_i * h_k(x) (SipccProblem.gated_rows; K = 0: none)
    gated: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def normal_forces(self, problem: SipccProblem) -> np.ndarray:
        """(N,) the forces complementary to g (zeros when the problem has no forces)."""
        if problem.force_dim == 0:
            return np.zeros(len(self.Y))
        return problem.normal_load(self.Z)


#: ``deepest`` argument of evaluate_point that skips the whole-domain query (no groups).
NO_DEEPEST = (np.zeros((0, 0)), np.zeros(0))


def evaluate_point(
    problem: SipccProblem,
    x: np.ndarray,
    Y: np.ndarray,
    Z: np.ndarray,
    extra: ExtraConstraints | None,
    *,
    with_gradient: bool = False,
    deepest: tuple[np.ndarray, np.ndarray] | None = None,
) -> PointEvaluation:
    """Evaluate g, the deepest points, h, s, the extra constraints and f afresh at (x, Y, Z).

    deepest: ``problem.deepest_points(x)`` already computed at this same x (reused, not recomputed);
    pass ``NO_DEEPEST`` to leave the max-violation term out (a lower bound of the merit).
    """
    N = len(Y)
    g = np.asarray(problem.constraint_values(x, Y), dtype=float).ravel() if N else np.zeros(0)
    Y_star, g_star = deepest if deepest is not None else problem.deepest_points(x)
    g_star = np.asarray(g_star, dtype=float).ravel()
    if N and problem.force_dim:
        A = problem.conic_matrix(Y)
        conic = np.einsum("iar,ir->ia", A, Z).ravel() if A.shape[1] else np.zeros(0)
    else:
        conic = np.zeros(0)
    if problem.num_aggregate:
        s = np.asarray(problem.aggregate(x, Y, Z)[0], dtype=float).ravel()
    else:
        s = np.zeros(0)
    extra_v = extra.violations(x) if extra is not None else np.zeros(0)
    f, df_dx, df_dZ = problem.objective(x, Y, Z)
    gated = np.zeros(0)
    if N and problem.force_dim:
        rows = np.asarray(problem.gated_row_points(Y), dtype=np.int64)
        if rows.size:
            gated = problem.normal_load(np.asarray(Z, dtype=float).reshape(N, -1))[rows] * np.asarray(
                problem.gated_rows_values(x, Y), dtype=float).ravel()
    return PointEvaluation(
        x=x,
        Y=Y,
        Z=Z,
        g=g,
        g_star=g_star,
        Y_star=np.asarray(Y_star, dtype=float).reshape(len(g_star), problem.index_dim),
        conic=conic,
        s=s,
        extra=extra_v,
        f=float(f),
        df_dx=np.asarray(df_dx, dtype=float).ravel() if with_gradient else None,
        df_dZ=np.asarray(df_dZ, dtype=float).ravel() if with_gradient else None,
        gated=gated,
    )


def with_deepest(problem: SipccProblem, ev: PointEvaluation) -> PointEvaluation:
    """ev (evaluated with NO_DEEPEST) completed by the whole-domain query at its x."""
    Y_star, g_star = problem.deepest_points(ev.x)
    g_star = np.asarray(g_star, dtype=float).ravel()
    return replace(
        ev, g_star=g_star, Y_star=np.asarray(Y_star, dtype=float).reshape(len(g_star), problem.index_dim)
    )


def violation_vector(problem: SipccProblem, ev: PointEvaluation, weights: MeritWeights) -> np.ndarray:
    """The weighted violation vector v of paper eq. (5) (its 1-norm enters the merit).

    Entries: min(g_i, 0); min(A_i z_i, 0); |g_i z_i[normal]|; max(load-gated row, 0); s; extra
    violations; and the max-violation term sum over groups of min(g*, 0), each family times its weight.
    """
    parts = [
        weights.constraint * np.minimum(ev.g, 0.0),
        weights.conic * np.minimum(ev.conic, 0.0),
        weights.complementarity * np.abs(ev.g * ev.normal_forces(problem)),
        weights.complementarity * np.maximum(ev.gated, 0.0),
        weights.balance * ev.s,
        weights.extra * ev.extra,
        np.array([weights.max_violation * np.minimum(ev.g_star, 0.0).sum()]),
    ]
    return np.concatenate(parts)


def merit(problem: SipccProblem, ev: PointEvaluation, weights: MeritWeights, mu: float) -> float:
    """phi = f + mu * ||v||_1 (paper eq. (5))."""
    return ev.f + mu * float(np.abs(violation_vector(problem, ev, weights)).sum())
