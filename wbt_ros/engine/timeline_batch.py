"""Several inputs in one call: what the node does with everything one executor wake-up received.

:func:`insert_batch` is the contract between the node and the timeline for a batch: the
result is the same as calling :meth:`Timeline.insert` for each ``(event, now_ns)`` in order
(the same final state bit for bit, the same per-item rejections, duplicates and counts), but
the outputs are reported once, merged, so the node publishes once per batch.

This first version is that loop (issue 18 item 2 replaces it with one rewind per batch, to the
earliest inserted stamp, checked exact against the loop).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .stamped_event import StampedEvent
from .timeline_entries import InsertResult
from .tracker import EventRejected, Outcome

if TYPE_CHECKING:
    from .timeline import Timeline

#: Most inputs one call takes (the node keeps the rest for its next wake-up, so a burst cannot
#: starve the executor).
MAX_BATCH_INPUTS = 512


@dataclass
class BatchResult:
    """Per input: its InsertResult, or the EventRejected it raised (too old, too new, ...);
    ``merged``: what the whole batch changed and committed, for one publish."""

    items: list[InsertResult | EventRejected] = field(default_factory=list)
    merged: InsertResult = field(default_factory=InsertResult)


def merge_into(total: InsertResult, part: InsertResult) -> None:
    """Add what ``part`` did to ``total`` (outcomes or-ed, lists concatenated, counts summed)."""
    total.outcome = Outcome(
        total.outcome.belief_changed or part.outcome.belief_changed,
        total.outcome.recommendation_due or part.outcome.recommendation_due,
    )
    total.reordered = total.reordered or part.reordered
    total.rejected.extend(part.rejected)
    total.rejected_restored += part.rejected_restored
    total.timeouts += part.timeouts
    total.evictions += part.evictions
    total.evicted = (total.evicted + part.evicted)[-16:]


def insert_batch(timeline: Timeline, items: Sequence[tuple[StampedEvent, int]]) -> BatchResult:
    """Insert ``items`` (at most :data:`MAX_BATCH_INPUTS`; ValueError beyond) in order."""
    if len(items) > MAX_BATCH_INPUTS:
        raise ValueError(f"{len(items)} inputs in one batch: at most {MAX_BATCH_INPUTS}")
    batch = BatchResult()
    for se, now_ns in items:
        try:
            part = timeline.insert(se, now_ns)
        except EventRejected as exc:
            batch.items.append(exc)
            continue
        batch.items.append(part)
        merge_into(batch.merged, part)
    return batch
