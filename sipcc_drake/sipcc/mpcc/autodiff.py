"""The AutoDiffXd glue of the MPCC's Python evaluators.

Evaluators receive AutoDiffXd from SNOPT (and floats plus AutoDiffXd from Ipopt). Each computes
its Jacobian with respect to its own bound variables in numpy; when the incoming derivative seed
is the identity (what both solvers send), the Jacobian is returned as the gradient directly,
otherwise chained with the seed.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff


def split_seed(v: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Values (n,) and derivative seed (n, m) of an evaluator input (seed None for floats)."""
    if v.dtype == object:
        return ExtractValue(v).ravel(), ExtractGradient(v)
    return np.asarray(v, dtype=float), None


def is_identity(seed: np.ndarray) -> bool:
    """True when the derivative seed (n, m) is the n x n identity (no chain rule needed)."""
    n, m = seed.shape
    return n == m and np.count_nonzero(seed) == n and bool(np.all(seed.diagonal() == 1.0))


def pack_values(values: np.ndarray, jacobian: np.ndarray, seed: np.ndarray | None) -> np.ndarray:
    """Return floats, or AutoDiffXd carrying J (fast path) or J @ seed."""
    if seed is None:
        return values
    if not is_identity(seed):
        jacobian = jacobian @ seed
    return InitializeAutoDiff(values, jacobian).ravel()
