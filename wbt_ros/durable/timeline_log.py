"""What the node journals about its ``Timeline``, and how a restart replays it.

The timeline is a deterministic function of the calls made on it, so the journal holds the
calls, not their results: ``{"op": "insert", "event": StampedEvent.to_dict(), "now_ns": N}``
for every :meth:`Timeline.insert` (rejected ones too: a too-old event still counts in
``too_old``), ``{"op": "advance", "now_ns": N}`` for every :meth:`Timeline.advance` (timeouts
fire and entries are committed there) and ``{"op": "reset"}`` for ``~/reset``.  A snapshot is
the checkpoint document (``{"kind": "wbt_ros/belief_checkpoint", "schema_version": 1,
**Timeline.state_dict()}``), so ``engine.checkpoint_document.validate_checkpoint`` checks a
snapshot and a legacy single-file checkpoint alike.  Restart = load the snapshot, then make
the journal's calls again in order: the same state as the uninterrupted run, bit for bit
(tested with kill -9 at random points of a reordered stream, ``tests/test_durable_timeline.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..engine.checkpoint import CHECKPOINT_KIND, CHECKPOINT_SCHEMA
from ..engine.timeline import StampedEvent, Timeline
from ..engine.tracker import EventRejected
from .records import JournalCorrupt
from .store import Recovered


def insert_record(se: StampedEvent, now_ns: int) -> dict[str, Any]:
    return {"op": "insert", "event": se.to_dict(), "now_ns": int(now_ns)}


def advance_record(now_ns: int) -> dict[str, Any]:
    return {"op": "advance", "now_ns": int(now_ns)}


RESET_RECORD: dict[str, Any] = {"op": "reset"}


def snapshot_document(timeline: Timeline) -> dict[str, Any]:
    """The snapshot of ``timeline``: the checkpoint document of ``engine/checkpoint.py``."""
    return {"kind": CHECKPOINT_KIND, "schema_version": CHECKPOINT_SCHEMA, **timeline.state_dict()}


def apply_record(timeline: Timeline, record: Any) -> None:
    """Make one journalled call again.  A rejection is the same as the first time (it was
    journalled because the call was made); ValueError/KeyError/TypeError for a malformed record."""
    op = record["op"]
    if op == "insert":
        try:
            timeline.insert(StampedEvent.from_dict(record["event"]), int(record["now_ns"]))
        except EventRejected:
            pass
    elif op == "advance":
        timeline.advance(int(record["now_ns"]))
    elif op == "reset":
        timeline.reset()
    else:
        raise ValueError(f"unknown op {str(op)[:40]!r}")


def restore(
    timeline: Timeline,
    recovered: Recovered,
    where: str,
    validate: Callable[[dict[str, Any]], dict[str, Any]] = lambda doc: doc,
) -> None:
    """Into a fresh ``timeline``: the snapshot (checked by ``validate``, which raises one line;
    ``Timeline.load_state`` raises CheckpointError) then the journal's calls.

    JournalCorrupt (one line) for a record that cannot be replayed; the timeline is then reset
    to the prior and the caller quarantines (``DurableState.quarantine``)."""
    if recovered.snapshot is not None:
        timeline.load_state(validate(recovered.snapshot), where)
    for index, record in enumerate(recovered.records):
        try:
            apply_record(timeline, record)
        except (KeyError, TypeError, ValueError) as exc:
            timeline.reset()
            raise JournalCorrupt(
                f"{where}: journal record {index} cannot be replayed ({exc.__class__.__name__}: {str(exc)[:200]})"
            ) from None
