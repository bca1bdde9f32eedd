"""Numbers and position vectors read from what a user typed or a file gave.

Each failure is an InputError naming where the value came from (a file and key, or a case field),
so a start or a setting is refused before any model is loaded or solved.
"""

from __future__ import annotations

import math

import numpy as np

from sipcc_drake.errors import InputError


def as_number(value, where: str, *, field: str | None = None) -> float:
    """float(value); InputError naming ``where`` (or, given a field, the field) if it is not a number."""
    if not isinstance(value, (bool, str)):
        try:
            return float(value)
        except (TypeError, ValueError, OverflowError):
            pass
    if field is not None:
        raise InputError(f"must be a number, got {value!r}", field=field)
    raise InputError(f"{where}: expected a number, got {value!r}")


def as_vector(values, n: int, where: str, *, field: str | None = None) -> np.ndarray:
    """(n,) floats of values; InputError naming ``where`` (or the field) otherwise."""
    try:
        q = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError) as e:
        problem = f"must be {n} numbers, got {str(values)[:80]!r}"
        raise (InputError(problem, field=field) if field else InputError(f"{where}: {problem}")) from e
    if q.shape != (n,):
        problem = f"must be {n} numbers (one per position), got {q.size}"
        raise InputError(problem, field=field) if field else InputError(f"{where}: {problem}")
    return q


def check_finite(q: np.ndarray, where: str, *, field: str | None = None) -> np.ndarray:
    """Return q itself; InputError naming ``where`` (or the field) and its NaN or inf entries."""
    if not np.all(np.isfinite(q)):
        bad = [i for i, v in enumerate(q) if not math.isfinite(v)]
        problem = f"has entries {bad} that are not finite (NaN or inf)"
        raise InputError(problem, field=field) if field else InputError(f"{where}: {problem}")
    return q
