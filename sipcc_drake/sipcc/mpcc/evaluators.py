"""The MPCC's Python evaluators: contact rows, a nonlinear aggregate equality, the objective,
and the approach cost (parts/contact_approach.py).

Each binds to the variables it uses only ([x, zN] for contact, [x, vec(Z)] for the aggregate
equality s = 0 (SipccProblem.aggregate: the one constraint summed over all index points, e.g. force
and torque balance) and the objective) and returns its Jacobian through autodiff.pack_values.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

from sipcc_drake.sipcc.mpcc.autodiff import is_identity, pack_values, split_seed
from sipcc_drake.sipcc.problem import SipccProblem


class MpccDeadline(Exception):
    """An MPCC solve passed the run's time limit (raised by an evaluator, EvaluatorCounter)."""


class EvaluatorCounter:
    """Evaluator calls per evaluator name, and the clock time the solve must stop at.

    Every evaluator reports here first, so this is where a solve in progress can be stopped:
    SNOPT's own "Time limit" did not stop a CPU-bound solve (TOOLCHAIN_NOTES), and one MPCC of a
    real hand ran 170 s past a 90 s run limit. An exception raised in an evaluator aborts the
    solver's Solve (Drake rethrows it as a RuntimeError naming it) and leaves the solver usable.
    """

    def __init__(self) -> None:
        self.calls: dict[str, int] = {}
        #: time.perf_counter() value past which hit() raises MpccDeadline (inf: never)
        self.deadline = math.inf

    def hit(self, name: str) -> None:
        """Count one call of the evaluator called name; raise MpccDeadline past the deadline."""
        self.calls[name] = self.calls.get(name, 0) + 1
        if time.perf_counter() > self.deadline:
            raise MpccDeadline(f"the solve passed its deadline in the {name} evaluator")

    @property
    def total(self) -> int:
        """Calls of all evaluators."""
        return sum(self.calls.values())


class ContactEvaluator:
    """Rows 0..N-1: g(x, y_i); rows N..2N-1: g(x, y_i) * z_i[normal] (2N rows over [x, zN]).

    Without forces (r = 0) only the first N rows, over x. When the problem names K > 1
    complementary columns (SipccProblem.normal_force_columns), zN is their N*K entries, point by
    point, and row N+i is g(x, y_i) times their sum.
    """

    def __init__(
        self, problem: SipccProblem, Y: np.ndarray, with_forces: bool, counter: EvaluatorCounter
    ) -> None:
        self.problem, self.Y, self.with_forces, self.counter = problem, Y, with_forces, counter
        self.n, self.N = problem.num_variables, len(Y)
        #: K, the complementary force columns per point (1 but for multi-field problems).
        self.num_columns = len(problem.normal_force_columns()) if with_forces else 0
        #: True when N complementarity slacks follow [x, zN] in the bound variables.
        self.elastic = False

    def values_and_jacobian(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows (2N,) (N without forces) at the float bound variables v, and their Jacobian."""
        n, N = self.n, self.N
        x = v[:n]
        g, Jg = self.problem.constraint(x, self.Y)
        g = np.asarray(g, dtype=float).ravel()
        if not self.with_forces:
            return g, np.asarray(Jg, dtype=float)
        K = self.num_columns
        if K == 1:
            zN = v[n : n + N]
        else:
            zN = v[n : n + N * K].reshape(N, K).sum(axis=1)
        J = np.zeros((2 * N, n + N * K + (N if self.elastic else 0)))
        J[:N, :n] = Jg
        J[N:, :n] = zN[:, None] * Jg
        for k in range(K):
            J[N + np.arange(N), n + K * np.arange(N) + k] = g
        product = g * zN
        if self.elastic:
            product = product - v[n + N * K :]
            J[N + np.arange(N), n + N * K + np.arange(N)] = -1.0
        return np.concatenate([g, product]), J

    def __call__(self, v: np.ndarray) -> np.ndarray:
        """The rows at v (floats, or AutoDiffXd carrying the Jacobian)."""
        self.counter.hit("contact")
        values, seed = split_seed(v)
        out, J = self.values_and_jacobian(values)
        return pack_values(out, J, seed)

    def sparsity_pattern(self) -> list[tuple[int, int]] | None:
        """Row i depends on the x entries of constraint_sparsity; row N+i also on z_i.

        None when the Jacobian is dense (Drake's default needs no pattern).
        """
        S = np.asarray(self.problem.constraint_sparsity(self.Y), dtype=bool)
        if not self.with_forces and S.all():
            return None
        rows, cols = np.nonzero(S)
        pattern = list(zip(rows.tolist(), cols.tolist()))
        if self.with_forces:
            K = self.num_columns
            pattern += list(zip((rows + self.N).tolist(), cols.tolist()))
            pattern += [(self.N + i, self.n + K * i + k) for i in range(self.N) for k in range(K)]
            if self.elastic:
                pattern += [(self.N + i, self.n + K * self.N + i) for i in range(self.N)]
        return pattern


class AggregateEvaluator:
    """s(x, Y, Z) over [x, vec(Z)], for problems whose aggregate is not linear."""

    def __init__(self, problem: SipccProblem, Y: np.ndarray, counter: EvaluatorCounter) -> None:
        self.problem, self.Y, self.counter = problem, Y, counter
        self.n, self.N, self.r = problem.num_variables, len(Y), problem.force_dim

    #: (m, 2m) [I, -I] when the aggregate is elastic (slack variables follow x and Z).
    slack_matrix: np.ndarray | None = None

    def values_and_jacobian(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """s (m,) at the float bound variables v, and its Jacobian (with the slacks' columns)."""
        nz = self.n + self.N * self.r
        x, Z = v[: self.n], v[self.n : nz].reshape(self.N, self.r)
        s, ds_dx, ds_dZ = self.problem.aggregate(x, self.Y, Z)
        s = np.asarray(s, dtype=float).ravel()
        J = np.hstack([ds_dx, ds_dZ])
        if self.slack_matrix is not None:
            s = s + self.slack_matrix @ v[nz:]
            J = np.hstack([J, self.slack_matrix])
        return s, J

    def __call__(self, v: np.ndarray) -> np.ndarray:
        """s at v (floats, or AutoDiffXd carrying the Jacobian)."""
        self.counter.hit("aggregate")
        values, seed = split_seed(v)
        out, J = self.values_and_jacobian(values)
        return pack_values(out, J, seed)


class ObjectiveEvaluator:
    """f(x, Y, Z) over [x, vec(Z)] with its gradient."""

    def __init__(self, problem: SipccProblem, Y: np.ndarray, counter: EvaluatorCounter) -> None:
        self.problem, self.Y, self.counter = problem, Y, counter
        self.n, self.N, self.r = problem.num_variables, len(Y), problem.force_dim

    def __call__(self, v: np.ndarray) -> Any:
        """f at v (a float, or an AutoDiffXd carrying the gradient)."""
        self.counter.hit("objective")
        values, seed = split_seed(v)
        x, Z = values[: self.n], values[self.n :].reshape(self.N, self.r)
        f, df_dx, df_dZ = self.problem.objective(x, self.Y, Z)
        if seed is None:
            return float(f)
        grad = np.concatenate([np.asarray(df_dx, float).ravel(), np.asarray(df_dZ, float).ravel()])
        if not is_identity(seed):
            grad = grad @ seed
        return AutoDiffXd(float(f), grad)


class ApproachEvaluator:
    """weight * sum_i g(x, y_i) over x: the index points' distances, the cost that moves a robot
    stalled apart toward contact (parts/contact_approach.py). weight: units of f per unit of g."""

    def __init__(
        self, problem: SipccProblem, Y: np.ndarray, weight: float, counter: EvaluatorCounter
    ) -> None:
        self.problem, self.Y, self.weight, self.counter = problem, Y, float(weight), counter

    def __call__(self, v: np.ndarray) -> Any:
        """The cost at x = v (a float, or an AutoDiffXd carrying the gradient)."""
        self.counter.hit("approach")
        x, seed = split_seed(v)
        g, Jg = self.problem.constraint(x, self.Y)
        value = self.weight * float(np.sum(g))
        if seed is None:
            return value
        grad = self.weight * np.asarray(Jg, dtype=float).sum(axis=0)
        if not is_identity(seed):
            grad = grad @ seed
        return AutoDiffXd(value, grad)


class GatedRowsEvaluator:
    """Row k: load_{i_k} * h_k(x), the load-gated rows (SipccProblem.gated_rows) over
    [x, zN of the gated points]: i_k = rows[k], and zN holds the K_c complementary columns of
    each gated row's point, row by row (K * K_c entries), whose sum is the load."""

    def __init__(self, problem: SipccProblem, Y: np.ndarray, rows: np.ndarray,
                 counter: EvaluatorCounter) -> None:
        self.problem, self.Y, self.rows, self.counter = problem, Y, np.asarray(rows, dtype=np.int64), counter
        self.n, self.K = problem.num_variables, len(self.rows)
        self.num_columns = len(problem.normal_force_columns())

    def values_and_jacobian(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The K rows at the float bound variables v, and their Jacobian (K, n + K * K_c)."""
        n, K, C = self.n, self.K, self.num_columns
        h, dh = self.problem.gated_rows(v[:n], self.Y)
        h = np.asarray(h, dtype=float).ravel()
        load = v[n : n + K * C].reshape(K, C).sum(axis=1)
        J = np.zeros((K, n + K * C))
        J[:, :n] = load[:, None] * np.asarray(dh, dtype=float)
        for c in range(C):
            J[np.arange(K), n + C * np.arange(K) + c] = h
        return load * h, J

    def __call__(self, v: np.ndarray) -> np.ndarray:
        """The rows at v (floats, or AutoDiffXd carrying the Jacobian)."""
        self.counter.hit("gated")
        values, seed = split_seed(v)
        out, J = self.values_and_jacobian(values)
        return pack_values(out, J, seed)

    def sparsity_pattern(self) -> list[tuple[int, int]]:
        """Row k depends on the x entries of gated_rows_sparsity and on its own load columns."""
        S = np.asarray(self.problem.gated_rows_sparsity(self.Y), dtype=bool)
        rows, cols = np.nonzero(S)
        pattern = list(zip(rows.tolist(), cols.tolist()))
        C = self.num_columns
        pattern += [(k, self.n + C * k + c) for k in range(self.K) for c in range(C)]
        return pattern
