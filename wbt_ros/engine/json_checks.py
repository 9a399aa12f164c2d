"""Checks of values read back from JSON (checkpoints): integers that are not booleans,
non-negative counts, identities within the bounds of :mod:`.text_bounds`.  ``ValueError``
(one bounded line) for a value that is not what it should be."""

from __future__ import annotations

from typing import Any, TypeGuard

from .text_bounds import identity_problem, shown_value


def is_int(value: Any) -> TypeGuard[int]:
    """An int, and not a bool (JSON ``true`` is not a count)."""
    return isinstance(value, int) and not isinstance(value, bool)


def count(value: Any, what: str) -> int:
    """``value`` if it is a non-negative integer, else ValueError."""
    if not is_int(value) or value < 0:
        raise ValueError(f"{what} {shown_value(value)} is not a non-negative integer")
    return value


def identity(value: Any, what: str) -> str:
    """``value`` if it is a valid identity (trip, road user, producer), else ValueError."""
    problem = identity_problem(value, what)
    if problem:
        raise ValueError(problem)
    return value
