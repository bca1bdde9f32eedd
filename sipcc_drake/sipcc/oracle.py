"""The oracle interface: which index points to instantiate next (paper Sec. III.B)."""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from sipcc_drake.sipcc.problem import SipccProblem


@dataclass(frozen=True)
class OracleQuery:
    """What an oracle sees at outer iteration k.

    x: (n,) current iterate. Y: (N, p) index points kept after the exchange.
    Z: (N, r) their forces. balance_residual: (m,) s(x, Y, Z), the paper's s_0.
    deepest: ``problem.deepest_points(x)`` when the solver already has it (the line search
    evaluated it at this x), else None: oracles may use it to skip a search.
    """

    x: np.ndarray
    Y: np.ndarray
    Z: np.ndarray
    balance_residual: np.ndarray
    deepest: tuple[np.ndarray, np.ndarray] | None = None


class Oracle(abc.ABC):
    """Proposes new index points; the solver dedups them against the kept set."""

    #: short name used in logs and results (e.g. "MVO").
    name: str = "oracle"

    @abc.abstractmethod
    def propose(self, problem: SipccProblem, query: OracleQuery) -> np.ndarray:
        """Return (M, p) index points to add (may be empty, shape (0, p))."""


class DeepestPointOracle(Oracle):
    """The maximum-violation oracle (the paper's MVO) in its generic form: each group's minimiser of g.

    Its name is "deepest point", not "MVO": that name belongs to the grasp's own MVO
    (grasp.oracles.MaximumViolationOracle, the same rule per robot link, whose name the result
    JSON carries), so a log or a result says which of the two ran.
    """

    name = "deepest point"

    def propose(self, problem: SipccProblem, query: OracleQuery) -> np.ndarray:
        """The deepest point of each group at query.x (the query's own when it has them)."""
        Y_star, _ = query.deepest if query.deepest is not None else problem.deepest_points(query.x)
        return Y_star
