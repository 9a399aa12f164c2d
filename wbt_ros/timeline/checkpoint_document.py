"""A parsed checkpoint document checked before anything is restored from it.

:func:`validate_checkpoint` takes the document as parsed (whatever the storage: today one
JSON file, ``engine.checkpoint.read_checkpoint``) and returns it when every field the node
relies on has its type and range, or raises one :class:`CheckpointError` line naming the
field.  It checks the envelope (kind, schema), the top-level state the outputs showed (model
fingerprint, belief vectors finite and normalised, protocol phase, counts non-negative
integers, other road users' wO), the timeline's counters and that every history entry is an
event the node could have accepted (an action "yes" or a report w=9 is not).  The timeline's
own rules (fold, stamps) are ``Timeline.load_state``'s; :func:`check_restored` then compares
the state the history re-applies to with the top-level state the file claims, so a file
edited in one place but not the other is refused rather than restored half-true.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..engine.checkpoint import CHECKPOINT_KIND, CHECKPOINT_SCHEMA, CheckpointError
from ..engine.events import CONTRIBUTORS
from ..engine.kernels import N_JOINT
from ..engine.tracker import DECISION_OPEN, IDLE, N_BINS, ROBOT_TURN

#: Deepest nesting a checkpoint has (timeline/fold/evicted/[agent, stamp] is 4) plus slack.
MAX_DEPTH = 12
#: How far a restored probability may differ from the one the file states (re-applying the
#: history on another CPU may round differently in the last bits).
RESTORE_TOLERANCE = 1e-9
#: Event record fields besides the event's own (``StampedEvent.to_dict``).
_RECORD_FIELDS = {"stamp_ns", "kind", "trip_id", "agent_id", "producer", "source"}
#: Written only when set (``rider_id``: a checkpoint without riders keeps its form).
_OPTIONAL_RECORD_FIELDS = {"rider_id"}
_PHASES = (IDLE, ROBOT_TURN, DECISION_OPEN)
_TIMELINE_COUNTERS = ("duplicates", "reorders", "too_old", "reported_evictions", "latest_stamp_ns")


def _fail(where: str, field: str, problem: str) -> CheckpointError:
    return CheckpointError(f"{where}: {field} {problem}")


def _count(value: Any) -> bool:
    """A non-negative integer (JSON has no other kind of count; True is not 1 here)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_depth(doc: Any, where: str, limit: int = MAX_DEPTH) -> None:
    """CheckpointError if lists/mappings nest deeper than ``limit`` (iterative: no recursion)."""
    stack = [(doc, 0)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, (list, dict)):
            if depth >= limit:
                raise CheckpointError(f"{where}: nested deeper than {limit} levels")
            items = value.values() if isinstance(value, dict) else value
            stack.extend((v, depth + 1) for v in items if isinstance(v, (list, dict)))


def check_probability_vector(where: str, field: str, value: Any, size: int) -> None:
    if not (isinstance(value, list) and len(value) == size and all(_real(v) and v >= 0 for v in value)):
        raise _fail(where, field, f"is not a list of {size} finite non-negative numbers")
    total = math.fsum(value)
    if abs(total - 1.0) > 1e-9:
        raise _fail(where, field, f"sums to {total:.12g}, not 1")


def check_tracker_state(state: Any, fingerprint: str, where: str, label: str = "") -> None:
    """The tracker's fields (``BeliefTracker.state_dict``) at ``label`` in the document."""
    at = f"{label}." if label else ""
    if not isinstance(state, Mapping):
        raise _fail(where, label or "document", "is not a mapping")
    if state.get("model_fingerprint") != fingerprint:
        raise CheckpointError(f"{where}: written for another model (fingerprint mismatch)")
    check_probability_vector(where, f"{at}wt", state.get("wt"), N_JOINT)
    check_probability_vector(where, f"{at}wo", state.get("wo"), N_BINS)
    if state.get("phase") not in _PHASES:
        raise _fail(where, f"{at}phase", f"must be one of {_PHASES}")
    for name in ("intention", "previous_intention"):
        if not (state.get(name) is None or _binary(state.get(name))):
            raise _fail(where, f"{at}{name}", "must be 0, 1 or null")
    if not _count(state.get("events_processed")):
        raise _fail(where, f"{at}events_processed", "must be a non-negative integer")
    agent, others = state.get("agent", ""), state.get("others", {})
    if not (agent is None or isinstance(agent, str)) or not isinstance(others, Mapping):
        raise _fail(where, f"{at}agent/others", "are malformed")
    for name, vec in others.items():
        check_probability_vector(where, f"{at}others[{str(name)[:40]!r}]", vec, N_BINS)


def check_event_record(where: str, index: int, record: Any) -> None:
    """A history entry is an event the node could have accepted, with all its fields typed."""
    field = f"timeline.history[{index}]"
    if not isinstance(record, Mapping):
        raise _fail(where, field, "is not a mapping")
    kind = record.get("kind")
    own = _EVENT_FIELDS.get(kind) if isinstance(kind, str) else None
    if own is None:
        raise _fail(where, f"{field}.kind", f"{str(kind)[:40]!r} is not an event kind")
    if set(record) - _OPTIONAL_RECORD_FIELDS != _RECORD_FIELDS | set(own):
        raise _fail(where, field, f"({kind}) has fields {sorted(map(str, record))[:12]}")
    if not _count(record["stamp_ns"]):
        raise _fail(where, f"{field}.stamp_ns", "must be a non-negative integer")
    for name in ("trip_id", "agent_id", "producer", "source", "rider_id"):
        if not isinstance(record.get(name, ""), str):
            raise _fail(where, f"{field}.{name}", "must be a string")
    for name, valid in own.items():
        if not valid(record[name]):
            raise _fail(where, f"{field}.{name}", f"{str(record[name])[:40]!r} is not a valid {kind} value")
    if kind == "RiderReport" and record["wellbeing"] is None and record["trust"] is None:
        raise _fail(where, field, "is a RiderReport with neither well-being nor trust")


def _binary(v: Any) -> bool:
    return v in (0, 1) and isinstance(v, int) and not isinstance(v, bool)


def _likert(v: Any) -> bool:
    return v is None or (_real(v) and 1.0 <= v <= 7.0)


#: Event kind -> its fields and the values the node accepts for them (as ``BeliefTracker`` does).
_EVENT_FIELDS: dict[str, dict[str, Any]] = {
    "Contributor": {"who": lambda v: v in CONTRIBUTORS},
    "RobotAction": {"action": _binary},
    "RiderIntention": {"intention": _binary},
    "ScooterAction": {"action": _binary},
    "RiderReport": {"wellbeing": _likert, "trust": _likert},
    "DecisionTimeout": {"opened_ns": _count},
}


def validate_checkpoint(doc: Any, fingerprint: str, where: str) -> dict[str, Any]:
    """``doc`` when it is a well-formed checkpoint of the model ``fingerprint``; else CheckpointError."""
    check_depth(doc, where)
    if not isinstance(doc, dict) or doc.get("kind") != CHECKPOINT_KIND:
        raise CheckpointError(f"{where}: not a wbt_ros belief checkpoint")
    if doc.get("schema_version") != CHECKPOINT_SCHEMA or isinstance(doc.get("schema_version"), bool):
        raise CheckpointError(
            f"{where}: checkpoint schema {str(doc.get('schema_version'))[:20]!r}, expected {CHECKPOINT_SCHEMA}"
        )
    check_tracker_state(doc, fingerprint, where)
    timeline = doc.get("timeline")
    if timeline is None:
        return doc
    if not isinstance(timeline, dict):
        raise _fail(where, "timeline", "is not a mapping")
    check_tracker_state(timeline.get("base"), fingerprint, where, "timeline.base")
    for name in _TIMELINE_COUNTERS:
        if not _count(timeline.get(name)):
            raise _fail(where, f"timeline.{name}", "must be a non-negative integer")
    if not (timeline.get("horizon_ns") is None or isinstance(timeline.get("horizon_ns"), int)):
        raise _fail(where, "timeline.horizon_ns", "must be an integer or null")
    history = timeline.get("history")
    if not isinstance(history, list):
        raise _fail(where, "timeline.history", "is not a list")
    for index, record in enumerate(history):
        check_event_record(where, index, record)
    if not isinstance(timeline.get("fold"), dict):
        raise _fail(where, "timeline.fold", "is not a mapping")
    if not isinstance(timeline.get("rider_trip", {}), dict):  # its fields: wbt_ros/riders/recording.py
        raise _fail(where, "timeline.rider_trip", "is not a mapping")
    return doc


def check_restored(doc: Mapping[str, Any], restored: Mapping[str, Any], where: str) -> None:
    """CheckpointError unless re-applying the history gave the state the file states at its top.

    ``restored`` is ``BeliefTracker.state_dict()`` after ``Timeline.load_state(doc)``."""
    for name, value in restored.items():
        given = doc.get(name)
        if name in ("wt", "wo"):
            same = np.allclose(np.asarray(given, dtype=float), value, rtol=0.0, atol=RESTORE_TOLERANCE)
        elif name == "others":
            same = (
                isinstance(given, Mapping)
                and set(given) == set(value)
                and all(
                    np.allclose(np.asarray(given[k], dtype=float), v, rtol=0.0, atol=RESTORE_TOLERANCE)
                    for k, v in value.items()
                )
            )
        else:
            same = given == value and type(given) is type(value)
        if not same:
            raise CheckpointError(
                f"{where}: inconsistent: its history re-applied gives another {name} than the file states"
            )
