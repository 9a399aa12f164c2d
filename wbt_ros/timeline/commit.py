"""The timeline's commit path: what happens when entries pass the horizon.

An entry stamped before the horizon is *committed*: no late event can rewind it any more.
Committing returns every applied entry in order as a :class:`~.records.Committed` record (the
fold state and the model after it: the node's rider layer records the trip from them), reports
the entries that never fitted as rejected, drops them from the history and trims the journals
the agent tables and the last-seen map keep for rewinds to what a retained entry can still be
rewound to.  Functions over a :class:`~.records.History`.
"""

from __future__ import annotations

import bisect

from .records import Committed, History, InsertResult
from .rewind import PutOff, before_commit


def commit(h: History, p: PutOff, max_agents: int, result: InsertResult) -> None:
    """Commit every entry stamped before the horizon (see the module docstring)."""
    keys, horizon = h.keys, h.horizon_ns
    # the entries stamped before the horizon: none when the first is not (one comparison, mostly),
    # else the first alone when the second is not (inputs in order: one a call), else bisected
    if not keys or keys[0][0] >= horizon:
        n = 0
    elif len(keys) == 1 or keys[1][0] >= horizon:
        n = 1
    else:
        n = bisect.bisect_left(keys, (horizon,))
    if n:
        if p.start is not None:
            before_commit(h, p, n, max_agents, result)  # what is committed is re-applied first
        result.committed += committed_records(h, n, result)
        del h.entries[:n]
        del h.keys[:n]
        forget_journal(h)
    if p.start is None and h.fold.evictions != h.reported_evictions:  # else known after the rewind
        report_evictions(h, result)


def committed_records(h: History, n: int, rejected: InsertResult | None = None) -> tuple[Committed, ...]:
    """``entries[:n]`` that applied, each with the fold state and model after it (the state
    before each of ``entries[:n + 1]`` is known: nothing before ``n`` is put off); with
    ``rejected``, the others that never fitted (a void timeout aside) are reported into it, in
    the same pass (the commit's: one loop over the entries it takes, not two)."""
    entries = h.entries
    last = len(entries) - 1
    out = []
    for i in range(n):
        entry = entries[i]
        rejection = entry.rejection
        if rejection is None:
            after = entries[i + 1].before if i < last else None
            if after is None:
                out.append(_new_tuple(Committed, (entry.event, h.fold, h.tracker.compiled)))
            else:
                out.append(_new_tuple(Committed, (entry.event, after.fold, after.tracker.compiled)))
        elif rejected is not None and not rejection.startswith("void"):
            rejected.rejected.append((entry.event, rejection))
            rejected.rejected_restored += entry.restored
    return tuple(out)


#: Builds a record without the NamedTuple's Python-level ``__new__`` (once per committed entry).
_new_tuple = tuple.__new__


def report_evictions(h: History, result: InsertResult) -> None:
    """Road users forgotten since the last report go into ``result``."""
    evictions = h.fold.evictions
    if evictions > h.reported_evictions:
        new = evictions - h.reported_evictions
        result.evictions += new
        result.evicted.extend(h.fold.recent_evictions[-new:])
    h.reported_evictions = evictions


def forget_journal(h: History) -> None:
    """Drop what no retained entry can be rewound to (keeps the agent tables' journals bounded)."""
    if h.entries:
        first = h.entries[0].before
        assert first is not None, "the first retained entry records the state before it"
        first.tracker.others.forget_before(first.tracker.others_mark)
        first.fold.last_seen.forget_before(first.seen_mark)
    else:
        h.tracker.others.forget_before(h.tracker.others.mark())
        h.fold.last_seen.forget_before(h.fold.last_seen.mark())
