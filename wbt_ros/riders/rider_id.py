"""The bounds on a rider id: an opaque identity, never personal data.

The node's identity bounds (``trip_id``, ``other_id``, ``producer``:
:func:`wbt_ros.engine.text_bounds.identity_problem`, at most
:data:`~wbt_ros.engine.text_bounds.MAX_ID_CHARS` characters from ASCII letters, digits and
``_ - . : / @ + #``), plus one rule of its own: a rider id is never empty.
"""

from __future__ import annotations

from typing import Any

from ..engine.text_bounds import MAX_ID_CHARS, identity_problem

MAX_RIDER_ID_CHARS = MAX_ID_CHARS


def rider_id_problem(value: Any, what: str = "rider id") -> str | None:
    """Why ``value`` is not a valid rider id (one bounded line), or None when it is."""
    if value == "":
        return f"{what} must not be empty"
    return identity_problem(value, what)


def check_rider_id(value: Any, what: str = "rider id") -> str:
    """``value`` if valid, else ValueError with the one-line reason."""
    problem = rider_id_problem(value, what)
    if problem:
        raise ValueError(problem)
    return value
