"""The SIPCC problem interface (paper Sec. III.A, problem (2)).

A concrete problem (the stable-grasp formulation, or the small reference
problems of the tests) subclasses :class:`SipccProblem`. The solver only ever
talks to this interface, so it knows nothing of robots.

Conventions
-----------
* ``x``: (n,) float, the finite decision variables.
* Index points are rows of a float array ``Y`` of shape (N, p); what a row
  means is the problem's business (the grasp uses ``[link_index, cloud_index]``).
  Float for every problem, so the solver stacks, compares and deduplicates the rows of any
  problem alike (a reference problem's rows are coordinates on its domain); a problem whose
  rows hold integer ids turns them back into ids in one checked place (the grasp's
  ``grasp.problem.index_point_ids``: whole numbers, within its links and cloud).
* Forces: ``Z`` of shape (N, r), ``Z >= 0`` elementwise; column
  ``normal_force_index`` is the component that takes part in complementarity. A problem
  that carries several force fields per point (one per load case) names every normal
  column in ``complementary_force_columns``: their sum takes part instead (with all
  forces >= 0, g * sum = 0 iff each is complementary).
* ``g(x, y) >= 0`` is the semi-infinite constraint (a signed distance for
  contact problems: negative means penetration).
* Pointwise conic constraint, linear in z and independent of x:
  ``conic_matrix(Y)[i] @ Z[i] >= 0``.
* Aggregate (integral) equality ``s(x, Y, Z) = s_x(x) + sum_i s_z(x, y_i, z_i) = 0``
  of ``num_aggregate`` rows: the paper's name for the one equality that sums over all index
  points together, where every other constraint holds point by point (in the grasp, force
  and torque balance: the contact forces cancel the object's weight and its torque). When
  ``aggregate_is_linear`` is True the problem also provides :meth:`aggregate_linear`
  (``s = s0 + B @ Z.ravel()``, constant in x) and the MPCC adds it as a linear constraint.
* Objective ``f_x(x) + sum_i f_z(x, y_i, z_i)``.
* Optional load-gated rows ``load_i * h_k(x) <= tau`` (:meth:`SipccProblem.gated_rows`):
  conditions on x that must hold only where an index point carries force.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class SuccessCondition:
    """One problem-specific condition of the success test: passes when ``value <= limit``.

    name: short identifier (JSON key); unit: of value and limit, for reports.
    """

    name: str
    value: float
    limit: float
    unit: str = ""

    @property
    def passed(self) -> bool:
        """value <= limit."""
        return bool(self.value <= self.limit)

    @property
    def ratio(self) -> float:
        """value / limit (0 when both are 0, inf for a positive value over a zero limit)."""
        if self.limit > 0:
            return float(self.value) / float(self.limit)
        return 0.0 if self.value <= 0 else math.inf


class SipccProblem(abc.ABC):
    """A semi-infinite program with complementarity constraints."""

    #: n, the number of decision variables x.
    num_variables: int
    #: r, the number of force variables per index point.
    force_dim: int
    #: the column of Z complementary to g (the normal force).
    normal_force_index: int
    #: the columns of Z whose sum is complementary to g; None: (normal_force_index,) alone.
    complementary_force_columns: tuple[int, ...] | None = None
    #: p, the number of columns of an index-point array.
    index_dim: int
    #: the number of rows of the aggregate equality s (the paper's equality summed over all
    #: index points; the grasp's force and torque balance, 6 rows).
    num_aggregate: int
    #: True when s = s0 + B(Y) @ vec(Z) with s0, B independent of x.
    aggregate_is_linear: bool = False

    def normal_force_columns(self) -> tuple[int, ...]:
        """The columns of Z whose sum is complementary to g (complementary_force_columns, or
        normal_force_index alone)."""
        if self.complementary_force_columns is None:
            return (int(self.normal_force_index),)
        return tuple(int(c) for c in self.complementary_force_columns)

    def normal_load(self, Z: np.ndarray) -> np.ndarray:
        """(N,) the force complementary to g at each point: the sum of the normal_force_columns of
        Z (N, r) (the one column itself when there is one)."""
        columns = self.normal_force_columns()
        if len(columns) == 1:
            return Z[:, columns[0]]
        return Z[:, list(columns)].sum(axis=1)

    # ----- decision variables -------------------------------------------------
    @abc.abstractmethod
    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of x, each (n,) (may hold -inf / inf)."""

    # ----- semi-infinite constraint -------------------------------------------
    @abc.abstractmethod
    def constraint(self, x: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g(x, y_i) for every row of Y, and its Jacobian.

        Returns ``(values (N,), jacobian (N, n))``; values are signed (negative =
        violated / penetrating).
        """

    def constraint_values(self, x: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """(N,) g(x, y_i) without the Jacobian (merit and success tests need only values)."""
        return np.asarray(self.constraint(x, Y)[0], dtype=float).ravel()

    def constraint_sparsity(self, Y: np.ndarray) -> np.ndarray:
        """(N, n) bool: which entries of x each g(x, y_i) may depend on (for any x)."""
        return np.ones((len(Y), self.num_variables), dtype=bool)

    @abc.abstractmethod
    def deepest_points(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The global minimisers of g over the whole domain Y, one per group.

        Groups are the problem's own (the grasp: one per robot link; a problem
        with one domain: a single group). Returns ``(Y_star (M, p), g_star (M,))``.
        Used for the merit's max-violation term, the g_min rule of Algorithm 1
        and the penetration test ``sum(max(0, -g_star)) < eps_p``.
        """

    def violating_points(self, x: np.ndarray, threshold: float, max_per_group: int) -> np.ndarray:
        """(M, p) index points with g(x, y) <= threshold, at most max_per_group per group, spread out.

        Queued for the next MPCC after a step went too deep: one deepest point per group does not
        stop a link from passing a thin wall somewhere else. Default: the deepest points at or
        below the threshold.
        """
        Y_star, g_star = self.deepest_points(x)
        return Y_star[g_star <= threshold]

    def guard_points(self, x: np.ndarray) -> np.ndarray:
        """(M, p) domain points where the next MPCC also asks g >= 0, with no force (ours).

        The MPCC sees the domain only at its index points, and its step may pass a group
        through the rest (a link through a thin wall); guards near the groups stop that inside
        the solve. Used when SipccSettings.guards.enabled. Default: none.
        """
        return np.zeros((0, self.index_dim))

    def index_distance(self, Y_a: np.ndarray, Y_b: np.ndarray) -> np.ndarray:
        """(Na, Nb) distances between index points; inf where not comparable.

        The exchange keeps new points at least ``min_index_separation`` from
        kept ones. Default: Euclidean distance between rows.
        """
        diff = Y_a[:, None, :] - Y_b[None, :, :]
        return np.linalg.norm(diff, axis=2)

    # ----- forces ---------------------------------------------------------------
    @abc.abstractmethod
    def conic_matrix(self, Y: np.ndarray) -> np.ndarray:
        """(N, m_h, r): the pointwise conic constraint A_i @ z_i >= 0 (may be m_h = 0)."""

    @abc.abstractmethod
    def aggregate(
        self, x: np.ndarray, Y: np.ndarray, Z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s(x, Y, Z) and its Jacobians: ``(s (m,), ds_dx (m, n), ds_dZ (m, N*r))``.

        s is the aggregate equality of paper problem (2): one constraint over all index points
        together (the sum of their contributions plus a term of x alone), e.g. force and torque
        balance; the solver asks s = 0 and reports ||s||_1 as the balance residual.
        ``ds_dZ`` columns follow ``Z.ravel()`` (row-major: point i, component j at
        column ``i * r + j``).
        """

    def aggregate_linear(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(s0 (m,), B (m, N*r))`` with s = s0 + B @ Z.ravel(); only when aggregate_is_linear."""
        raise NotImplementedError

    # ----- objective ------------------------------------------------------------
    @abc.abstractmethod
    def objective(
        self, x: np.ndarray, Y: np.ndarray, Z: np.ndarray
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """f and its gradients: ``(f, df_dx (n,), df_dZ (N*r,))``."""

    def objective_closed_form(self, Y: np.ndarray) -> tuple | None:
        """Optional: f as ``0.5 x^T Q x + b^T x + c + w @ Z.ravel()``; returns (Q, b, c, w) or None.

        When given, the MPCC uses Drake's own quadratic and linear costs instead of a Python
        cost over every variable (whose AutoDiff gradient grows with (n + N r)^2). It must agree
        with :meth:`objective`, which the merit function still uses.
        """
        return None

    # ----- load-gated rows (optional) --------------------------------------------
    def gated_row_points(self, Y: np.ndarray) -> np.ndarray:
        """(K,) int: the rows of Y (N, p) that carry a load-gated row h_k(x) <= 0 (gated_rows);
        an index point may appear more than once. It must depend on Y alone: an MPCC fixes its
        row count when it is built. Default: none (K = 0)."""
        return np.zeros(0, dtype=np.int64)

    def gated_rows(self, x: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Load-gated rows ``(h (K,), dh/dx (K, n))``: h_k(x) <= 0 must hold wherever index point
        gated_row_points(Y)[k] carries force (a contact only where the geometry can carry it).

        The MPCC asks ``load_i * h_k(x) <= tau``, relaxed like the complementarity rows
        (load: the sum of normal_force_columns), and the merit counts ``max(load_i * h_k, 0)``
        with the complementarity weight, so that the line search keeps what the MPCC found.
        Default: none."""
        return np.zeros(0), np.zeros((0, self.num_variables))

    def gated_rows_values(self, x: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """(K,) h of gated_rows without the Jacobian (the merit needs only values)."""
        return np.asarray(self.gated_rows(x, Y)[0], dtype=float).ravel()

    def gated_rows_sparsity(self, Y: np.ndarray) -> np.ndarray:
        """(K, n) bool: which entries of x each h_k may depend on (for any x). Default: all."""
        return np.ones((len(self.gated_row_points(Y)), self.num_variables), dtype=bool)

    # ----- optional hooks -------------------------------------------------------
    def add_extra_constraints(self, prog: Any, x_vars: np.ndarray) -> list[Any]:
        """Add constraints on x alone to a Drake MathematicalProgram (self-collision,
        joint couplings, ...) and return their bindings.

        The solver measures their violation (through the bindings, against their
        bounds) in the merit function. Default: none.

        Called once per outer iteration on that iteration's fresh MPCC program, and
        once per solve on a private program used only to measure violations: it must
        be repeatable and bind only entries of ``x_vars``.
        """
        return []

    def success_conditions(self, x: np.ndarray, Y: np.ndarray, Z: np.ndarray) -> list[SuccessCondition]:
        """Conditions of the success test beyond the paper's three, evaluated afresh at (x, Y, Z).

        A problem whose absolute tolerances cannot tell a solution from a near miss (a light
        object's weight is below the paper's balance tolerance) states its own scale-aware
        conditions here; every one must hold for "converged". Default: none.
        """
        return []

    def refine(self, x: np.ndarray, Y: np.ndarray, Z: np.ndarray) -> np.ndarray | None:
        """A nearby x at which :meth:`success_conditions` are better met with Y and Z unchanged
        (the grasp moves its loaded contacts onto the links' true surfaces), or None.

        Used when SipccSettings.refinement.enabled; the solver adopts it only when the success
        test then passes. Default: None (nothing to refine).
        """
        return None

    def describe_index_points(self, Y: np.ndarray) -> list[str]:
        """Human-readable labels of index points, for logs."""
        return [str(row.tolist()) for row in Y]
