"""The timeline's commit path: what happens when entries pass the horizon.

An entry stamped before the horizon is *committed*: no late event can rewind it any more.
Committing tells the commit listener (the node's rider layer records the trip from it) every
applied entry in order with the fold state and the trip's model after it, reports the
entries that never fitted as rejected, drops them from the history and trims the journals the
agent tables and the last-seen map keep for rewinds to what a retained entry can still be
rewound to.  These are methods of :class:`~.timeline.Timeline` (bound there by name), kept
here because they are one idea: the history's end.
"""

from __future__ import annotations

import bisect
from typing import TYPE_CHECKING

from .timeline_entries import InsertResult

if TYPE_CHECKING:
    from .timeline import Timeline


def commit(tl: Timeline, result: InsertResult) -> None:
    """Commit every entry stamped before the horizon (see the module docstring)."""
    n = bisect.bisect_left(tl.keys, (tl.horizon_ns,))
    if n:
        if tl._deferral is not None:  # what is committed must be re-applied first
            tl._deferral.committing(tl, n, result)
        if tl.commit_listener is not None:
            tl._tell_committed(n)
        for entry in tl.entries[:n]:
            if entry.rejection is not None and not entry.rejection.startswith("void"):
                result.rejected.append((entry.event, entry.rejection))
                result.rejected_restored += entry.restored
        del tl.entries[:n]
        del tl.keys[:n]
        tl._forget_journal()
    if tl._deferral is None or tl._deferral.start is None:  # else known after the rewind
        tl._report_evictions(result)


def report_evictions(tl: Timeline, result: InsertResult) -> None:
    """Road users forgotten since the last report go into ``result``."""
    evictions = tl.fold.evictions
    if evictions > tl._reported_evictions:
        new = evictions - tl._reported_evictions
        result.evictions += new
        result.evicted.extend(tl.fold.recent_evictions[-new:])
    tl._reported_evictions = evictions


def tell_committed(tl: Timeline, n: int) -> None:
    """The listener gets ``entries[:n]`` that applied, each with the fold state and model after it."""
    for i, entry in enumerate(tl.entries[:n]):
        if entry.rejection is None:
            after = tl.entries[i + 1].before if i + 1 < len(tl.entries) else None
            fold, compiled = (after[1], after[0][7]) if after else (tl.fold, tl.tracker.compiled)
            tl.commit_listener(entry.event, fold, compiled)


def forget_journal(tl: Timeline) -> None:
    """Drop what no retained entry can be rewound to (keeps the agent tables' journals bounded)."""
    if tl.entries:
        (tracker_snap, fold, fold_mark) = tl.entries[0].before  # type: ignore[misc]
        table, mark = tracker_snap[5]
        table.forget_before(mark)
        fold.last_seen.forget_before(fold_mark)
    else:
        tl.tracker.others.forget_before(tl.tracker.others.mark())
        tl.fold.last_seen.forget_before(tl.fold.last_seen.mark())


__all__ = ["commit", "forget_journal", "report_evictions", "tell_committed"]
