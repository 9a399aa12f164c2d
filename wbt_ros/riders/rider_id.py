"""The bounds on a rider id: an opaque identity, never personal data.

The same bounds as the node's other identities (``trip_id``, ``other_id``, ``producer``: issue
17's ``engine/text_bounds.py`` on h17time's branch): at most :data:`MAX_RIDER_ID_CHARS`
characters from ASCII letters, digits and ``_ - . : / @ + #``; a rider id must also be
non-empty.  Written here until that helper lands on main; then :func:`rider_id_problem`
should call its ``identity_problem`` (same limit, same characters) and keep only the
non-empty rule.
"""

from __future__ import annotations

import re
from typing import Any

MAX_RIDER_ID_CHARS = 64
ID_CHARACTERS = r"A-Za-z0-9_\-.:/@+#"
_ID = re.compile(f"[{ID_CHARACTERS}]+")
_SHOWN = 40  # characters of a rejected id shown in the reason


def rider_id_problem(value: Any, what: str = "rider id") -> str | None:
    """Why ``value`` is not a valid rider id (one bounded line), or None when it is."""
    if not isinstance(value, str):
        return f"{what} must be a string, got {type(value).__name__}"
    shown = repr(value[:_SHOWN]) + (f"... ({len(value)} characters)" if len(value) > _SHOWN else "")
    if not value:
        return f"{what} must not be empty"
    if len(value) > MAX_RIDER_ID_CHARS:
        return f"{what} {shown} is longer than {MAX_RIDER_ID_CHARS} characters"
    if not _ID.fullmatch(value):
        bad = next(c for c in value if not _ID.fullmatch(c))
        return (
            f"{what} {shown} holds {bad!r}: only ASCII letters, digits and '_-.:/@+#' are accepted "
            f"(at most {MAX_RIDER_ID_CHARS} characters)"
        )
    return None


def check_rider_id(value: Any, what: str = "rider id") -> str:
    """``value`` if valid, else ValueError with the one-line reason."""
    problem = rider_id_problem(value, what)
    if problem:
        raise ValueError(problem)
    return value
