"""Bounds on text that comes from input: identities, and how a received value is shown.

Every log line, ``/diagnostics`` value and checkpoint field that carries something a producer
sent goes through this module, on every topic, so that one 1 MB string can never become a
1 MB warning repeated at 1 Hz or a 10 MB checkpoint rewritten after every input:

* **Identities** (``trip_id``, ``other_id``, ``producer`` of an ``InteractionEvent``): at most
  :data:`MAX_ID_CHARS` characters from :data:`ID_CHARACTERS` (ASCII letters, digits and
  ``_ - . : / @ + #``; empty = the default).  :func:`identity_problem` says why one is not.
* **Shown values** (:func:`shown_value`): ``repr`` of a received value, at most
  :data:`SHOWN_VALUE_CHARS` characters (or :data:`SHOWN_ARRAY_ENTRIES` array entries) and its
  length.
* **Lines** (:func:`bounded`): any text built from input, cut to :data:`MAX_LINE_CHARS`.

ROS-free (the engine validates checkpoints with it; ``msg_adapters`` shows messages with it).
"""

from __future__ import annotations

import re
from typing import Any

#: Longest trip_id, other_id or producer accepted (characters).  A UUID is 36, a
#: ``trip-2026-12-16T22:59:01Z-scooter17`` 36: 64 leaves room and keeps every line short.
MAX_ID_CHARS = 64
#: The characters an identity may hold, as a regular-expression class.
ID_CHARACTERS = r"A-Za-z0-9_\-.:/@+#"
_ID = re.compile(f"[{ID_CHARACTERS}]*")
#: At most this many characters of a received value are shown in a reason.
SHOWN_VALUE_CHARS = 80
SHOWN_ARRAY_ENTRIES = 8
#: Longest log line or /diagnostics value built from input (characters).
MAX_LINE_CHARS = 1000


#: Identities already found valid, at most ``_MAX_KNOWN_IDS`` (then forgotten all at once):
#: inputs repeat a few trip, other and producer ids, and the node checks three per input.  Read
#: only outside this module: a caller may test ``type(v) is str and v in KNOWN_IDS`` for each of
#: an input's ids (a set lookup, no Python call) and call :func:`identities_problem` only when
#: one is not there (the adapter's and the timeline's per-input path, ``benchmarks/bench_trace.py``).
KNOWN_IDS: set[str] = set()
_MAX_KNOWN_IDS = 1024


def identity_problem(value: Any, what: str) -> str | None:
    """Why ``value`` is not a valid identity (one bounded line), or None when it is."""
    if type(value) is str and value in KNOWN_IDS:
        return None
    if not isinstance(value, str):
        return f"{what} must be a string, got {type(value).__name__}"
    if len(value) > MAX_ID_CHARS:
        return f"{what} {shown_value(value)} is longer than {MAX_ID_CHARS} characters"
    if not _ID.fullmatch(value):
        bad = next(c for c in value if not _ID.fullmatch(c))
        return (
            f"{what} {shown_value(value)} holds {bad!r}: only ASCII letters, digits and "
            f"'_-.:/@+#' are accepted (at most {MAX_ID_CHARS} characters)"
        )
    if type(value) is str:
        if len(KNOWN_IDS) >= _MAX_KNOWN_IDS:
            KNOWN_IDS.clear()
        KNOWN_IDS.add(value)
    return None


def identities_problem(values: tuple[Any, ...], names: tuple[str, ...]) -> str | None:
    """:func:`identity_problem` of each value (named by ``names``): the first problem, or None.

    One call for a message's identities: an input's trip, other, producer and rider ids are
    nearly always ones already seen, answered here from the set without a call each."""
    known = KNOWN_IDS
    for value, what in zip(values, names):
        if type(value) is str and value in known:
            continue
        problem = identity_problem(value, what)
        if problem:
            return problem
    return None


def shown_value(value: Any) -> str:
    """``repr`` of a received value, bounded: the first 80 characters (or 8 array entries)
    and the total length, e.g. ``'yyyy...' (1000000 characters)``."""
    if isinstance(value, str):
        if len(value) <= SHOWN_VALUE_CHARS:
            return repr(value)
        return f"{value[:SHOWN_VALUE_CHARS]!r}... ({len(value)} characters)"
    if isinstance(value, (list, tuple)) or (
        hasattr(value, "__len__") and hasattr(value, "__getitem__") and not isinstance(value, (bytes, dict))
    ):
        try:
            items = list(value[: SHOWN_ARRAY_ENTRIES + 1])
            n = len(value)
        except Exception:  # noqa: BLE001 -- showing must never raise
            items = None
        if items is not None:
            items = [float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x for x in items]
            if n <= SHOWN_ARRAY_ENTRIES:
                return _cut(repr(items), 2 * SHOWN_VALUE_CHARS)
            return _cut(f"{repr(items[:SHOWN_ARRAY_ENTRIES])[:-1]}, ...] ({n} entries)", 2 * SHOWN_VALUE_CHARS)
    try:
        text = repr(value)
    except Exception as exc:  # noqa: BLE001 -- showing must never raise
        text = f"<{type(value).__name__}: repr failed ({exc.__class__.__name__})>"
    return _cut(text, 2 * SHOWN_VALUE_CHARS)


def bounded(text: Any, limit: int = MAX_LINE_CHARS) -> str:
    """``str(text)`` cut to ``limit`` characters (with the full length said), on one line."""
    text = str(text).replace("\n", "\\n").replace("\r", "\\r")
    return _cut(text, limit)


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"
