"""Checks of the settings dataclasses: every field's type from its annotation, then its range.

A settings object built from a JSON file, a CLI flag or a typo in a script fails at once with an
InputError naming ``Class.field``, what was expected and what was given, instead of deep inside
a solve. ``check_fields(self, positive=(...), ...)`` is called from each ``__post_init__``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from collections.abc import Iterable
from functools import lru_cache
from typing import Any

from sipcc_drake.errors import InputError


@lru_cache(maxsize=None)
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _matches(value: Any, hint: Any) -> bool:
    """Whether value fits the annotation (numbers for float, whole numbers for int; others loosely)."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, arg) for arg in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is float:
        return _is_number(value) and not math.isnan(float(value))
    if hint is int:
        return isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if hint is bool:
        return isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if origin in (tuple, list):
        return isinstance(value, (tuple, list))
    if origin is dict:
        return isinstance(value, dict)
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True  # Any, Literal and the like: not checked here


def _describe(hint: Any) -> str:
    if isinstance(hint, type):
        return hint.__name__
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return " | ".join("None" if a is type(None) else _describe(a) for a in args)
    return str(hint).replace("typing.", "")


def require(condition: bool, where: str, message: str) -> None:
    """InputError(f"{where}: {message}") unless condition."""
    if not condition:
        raise InputError(f"{where}: {message}")


def check_fields(
    obj: Any,
    *,
    positive: Iterable[str] = (),
    non_negative: Iterable[str] = (),
    at_least_one: Iterable[str] = (),
    fractions: Iterable[str] = (),
    choices: dict[str, Iterable[Any]] | None = None,
) -> None:
    """Check every field of the dataclass obj against its annotation, then the named ranges.

    positive: > 0 (inf allowed); non_negative: >= 0; at_least_one: whole numbers >= 1;
    fractions: in [0, 1]; choices: field -> accepted values. None passes the range checks (a
    field typed ``X | None`` uses None for "off").
    """
    cls = type(obj)
    hints = _hints(cls)
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if not _matches(value, hints[f.name]):
            raise InputError(
                f"{cls.__name__}.{f.name}: expected {_describe(hints[f.name])}, got {value!r}"
            )

    def values(names: Iterable[str]):
        for name in names:
            value = getattr(obj, name)
            if value is not None:
                yield name, value

    for name, value in values(positive):
        require(value > 0, f"{cls.__name__}.{name}", f"must be > 0, got {value!r}")
    for name, value in values(non_negative):
        require(value >= 0, f"{cls.__name__}.{name}", f"must be >= 0, got {value!r}")
    for name, value in values(at_least_one):
        require(value >= 1, f"{cls.__name__}.{name}", f"must be >= 1, got {value!r}")
    for name, value in values(fractions):
        require(0 <= value <= 1, f"{cls.__name__}.{name}", f"must be in [0, 1], got {value!r}")
    for name, accepted in (choices or {}).items():
        accepted = tuple(accepted)
        value = getattr(obj, name)
        require(value in accepted, f"{cls.__name__}.{name}", f"got {value!r}; accepted: {accepted}")
