"""Several inputs in one call: what the node does with everything one executor wake-up received.

:func:`insert_batch` is the contract between the node and the timeline for a batch: the
result is the same as calling :meth:`Timeline.insert` for each ``(event, now_ns)`` in order,
but the history is rewound once for the batch instead of once per late event, and the
outputs are reported once, merged, so the node publishes once per batch.

**How.**  Each input goes through ``Timeline.insert`` itself (the same time, identity,
duplicate and scheduling checks, the same horizon, the same commits and history bound, with
that input's ``now_ns``), while a :class:`Deferral` is set on the timeline: an entry that
lands before later ones is put in its place in ``entries``/``keys`` but not re-applied, and
neither is anything after it (``start``: the earliest such index).  The tracker then still
holds the state before ``start``, and nothing reads it until the rewind:

* at the end of the batch, the entries from ``start`` are re-applied once;
* a commit that reaches ``start`` (the horizon passed an entry put off) first re-applies
  only the entries it commits, so their rejections are known when they are reported, and
  goes on putting off the rest;
* a decision timeout can fire only when ``now_ns`` reaches ``open_ns + decision_timeout``
  for a decision open in the state after the batch's entries.  That ``open_ns`` is either
  the one of the state before ``start`` or the stamp of a scooter contributor at or after
  ``entries[start]``: while ``now_ns`` is before the earlier of the two plus the timeout,
  none can fire and nothing is done; otherwise the entries are re-applied first and the
  timeline's own timeout code runs, as in the loop.

**Exact** (tested against the loop, ``tests/test_timeline_batch.py``): the final
``Timeline.state_dict()`` and tracker (belief bit for bit, recommendation); per input, the
EventRejected raised (type and text), ``duplicate``, ``scheduled``, ``reordered``,
``timeouts``, ``rejected`` and ``rejected_restored`` (the commits happen at the same inputs,
with the same reasons); the counters ``duplicates``, ``reorders``, ``too_old``, ``too_new``.

**Not per input** (say so to whoever reads them): ``outcome`` -- a rewind's change (state
before the first entry put off against the state after the rewind, the test one late event
gets) is reported on the input at which the rewind happened, the last one for the final
rewind.  ``merged.outcome`` says True wherever the loop's merged flags do, except for changes
that cancel out bit for bit within the batch (nothing to publish then), and may say
``recommendation_due`` where the loop's appended entries said none (a phase change the
comparison sees).  ``pending`` -- the entry's status at the end of the batch (a later input may have made
it fit).  ``evictions``/``evicted`` -- reported when the state is known (a commit with nothing
put off, or the end of the batch); the total equals the loop's unless a rewind lowered the
count of evictions in between (a late trip change), where the loop adds each rise.

**Cost.**  At most :data:`MAX_BATCH_INPUTS` inputs a call (the node keeps the rest for its next
wake-up, so a burst cannot starve the executor).  Each retained entry is re-applied at most
once a batch (a partial rewind re-applies only entries that are then committed), so one batch
costs the checks of its inputs plus one refold of at most ``MAX_HISTORY_ENTRIES`` entries and
of those committed during it; a batch in which a decision timeout may fire re-applies once more
per input that may fire one (the loop's cost for those inputs).  A batch of one input is
``Timeline.insert`` itself.  Measured against the loop: ``benchmarks/bench_timeline_batch.py``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .belief import Belief
from .stamped_event import StampedEvent
from .timeline_entries import InsertResult, _Entry, merged_outcome, same_belief
from .tracker import EventRejected, Outcome

if TYPE_CHECKING:
    from .timeline import Timeline

#: Most inputs one call takes (the node keeps the rest for its next wake-up, so a burst cannot
#: starve the executor).
MAX_BATCH_INPUTS = 512


@dataclass
class BatchResult:
    """Per input: its InsertResult, or the EventRejected it raised (too old, too new, ...);
    ``merged``: what the whole batch changed and committed, for one publish; ``rewinds`` and
    ``reapplied``: how many rewinds the batch put off and made, and how many entries they
    re-applied (0 for a batch of one input: ``Timeline.insert`` itself inserts it)."""

    items: list[InsertResult | EventRejected] = field(default_factory=list)
    merged: InsertResult = field(default_factory=InsertResult)
    rewinds: int = 0
    reapplied: int = 0


def merge_into(total: InsertResult, part: InsertResult) -> None:
    """Add what ``part`` did to ``total`` (outcomes or-ed, lists concatenated, counts summed)."""
    total.outcome = merged_outcome(total.outcome, part.outcome)
    total.reordered = total.reordered or part.reordered
    total.rejected.extend(part.rejected)
    total.rejected_restored += part.rejected_restored
    total.timeouts += part.timeouts
    total.evictions += part.evictions
    total.evicted = (total.evicted + part.evicted)[-16:]


class Deferral:
    """The rewinds a batch puts off (see the module docstring); set on the timeline only while
    :func:`insert_batch` runs."""

    __slots__ = ("start", "belief", "signature", "placed", "rewinds", "reapplied")

    def __init__(self) -> None:
        #: Earliest entry not re-applied since an entry was put at or before it (None = the
        #: tracker holds the state after every entry).
        self.start: int | None = None
        self.belief: Belief | None = None  # the state when the first entry was put off
        self.signature: tuple = ()
        self.placed: list[tuple[InsertResult, _Entry]] = []  # each input's entry, for ``pending``
        self.rewinds = 0
        self.reapplied = 0

    def place(
        self, tl: Timeline, se: StampedEvent, key: tuple, idx: int, result: InsertResult, restored: bool
    ) -> _Entry | None:
        """Put ``se`` at ``idx`` without re-applying; None = nothing is put off and it goes at the
        end: the timeline applies it now, as it would alone."""
        at_end = idx == len(tl.entries)
        if at_end and self.start is None:
            return None
        entry = _Entry(se, key, restored)
        if at_end:  # after an entry put off: its state is computed by the rewind
            tl.entries.append(entry)
            tl.keys.append(key)
        else:
            entry.before = tl.entries[idx].before  # valid at idx <= start, where it is needed
            tl.entries.insert(idx, entry)
            tl.keys.insert(idx, key)
            tl.reorders += 1
            result.reordered = True
            if self.start is None:
                self.start, self.belief, self.signature = idx, tl.tracker.belief, tl._rec_signature()
            else:
                self.start = min(self.start, idx)
        result.pending = None
        return entry

    def rewind(self, tl: Timeline, result: InsertResult, stop: int | None = None) -> None:
        """Re-apply the entries from ``start`` (to ``stop`` only: those a commit is about to take)."""
        if self.start is None:
            return
        end = len(tl.entries) if stop is None else min(stop, len(tl.entries))
        tl._refold(self.start, end)
        self.rewinds += 1
        self.reapplied += end - self.start
        if end < len(tl.entries):
            self.start = end  # the state before entries[end] was recorded there
            return
        self.start = None
        assert self.belief is not None
        changed = Outcome(not same_belief(self.belief, tl.tracker.belief), self.signature != tl._rec_signature())
        result.outcome = merged_outcome(result.outcome, changed)

    def committing(self, tl: Timeline, n: int, result: InsertResult) -> None:
        """Before ``entries[:n]`` are committed: re-apply those put off; shift ``start``."""
        if self.start is None:
            return
        if n > self.start:
            self.rewind(tl, result, stop=n)
        if self.start is not None:
            self.start -= n

    def fire_timeouts(self, tl: Timeline, now_ns: int, result: InsertResult) -> None:
        """The timeline's timeout rule, after a rewind when one may fire at ``now_ns``."""
        if self.start is not None:
            first = tl.entries[self.start]
            assert first.before is not None
            opened = first.before[1].open_ns  # the fold state before ``start``
            earliest = first.event.stamp_ns if opened is None else min(opened, first.event.stamp_ns)
            if not tl.timeout_ns or now_ns < earliest + tl.timeout_ns:
                return  # no decision open after the batch's entries can have timed out yet
            self.rewind(tl, result)
        tl._deferral = None
        try:
            tl._fire_timeouts(now_ns, result)
        finally:
            tl._deferral = self


def insert_batch(timeline: Timeline, items: Sequence[tuple[StampedEvent, int]]) -> BatchResult:
    """Insert ``items`` (at most :data:`MAX_BATCH_INPUTS`; ValueError beyond) in order, one
    rewind for the batch (see the module docstring)."""
    if len(items) > MAX_BATCH_INPUTS:
        raise ValueError(f"{len(items)} inputs in one batch: at most {MAX_BATCH_INPUTS}")
    if timeline._deferral is not None:
        raise RuntimeError("insert_batch called while another batch is being inserted")
    if len(items) == 1:  # nothing to put off: the loop itself (``merged`` is its one result)
        try:
            part = timeline.insert(*items[0])
        except EventRejected as exc:
            return BatchResult([exc])
        return BatchResult([part], part)
    batch = BatchResult()
    deferral = timeline._deferral = Deferral()
    last = InsertResult()  # the input the final rewind is reported on
    try:
        for se, now_ns in items:
            try:
                part = timeline.insert(se, now_ns)
            except EventRejected as exc:
                batch.items.append(exc)
                continue
            batch.items.append(part)
            last = part
    finally:  # whatever happened, the tracker holds the state after every entry again
        timeline._deferral = None
        deferral.rewind(timeline, last)
        timeline._report_evictions(last)
    for result, entry in deferral.placed:
        result.pending = entry.rejection
    for item in batch.items:
        if isinstance(item, InsertResult):
            merge_into(batch.merged, item)
    batch.rewinds, batch.reapplied = deferral.rewinds, deferral.reapplied
    return batch
