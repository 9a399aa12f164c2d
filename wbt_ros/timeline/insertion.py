"""The one insert path: a batch of inputs (robot_localization's shape: queue what arrived,
revert once to the earliest, integrate in stamp order).  ``Timeline.insert`` is a batch of
one input, ``Timeline.advance`` a batch of none; the node gives each executor wake-up's
inputs as one batch.

**How.**  Each input goes through the same checks in order, with its own ``now_ns`` (time and
identity bounds, duplicates, scheduling of an event stamped ahead of the clock), then takes
its place: an entry at the end of a history with nothing put off is applied at once; one that
lands before later entries is put in its place in ``entries``/``keys`` but not re-applied, and
neither is anything after it (:class:`~.rewind.PutOff`).  Then time passes for that input
(scheduled events come due, decision timeouts fire, the horizon moves, old entries are
committed).  The rewind put off is made once:

* at the end of the batch, from the earliest entry put off;
* before a commit reaches it (the horizon passed an entry put off): only the entries it
  commits, so their rejections are known when they are reported;
* before a decision timeout may fire: a timeout can fire only when ``now_ns`` reaches
  ``open_ns + decision_timeout`` for a decision open after the batch's entries, whose
  ``open_ns`` is the one of the state before the earliest entry put off or the stamp of a
  scooter contributor at or after it; while ``now_ns`` is before the earlier of the two plus
  the timeout, none can fire and nothing is done.  A timeout entry is re-applied at once
  (whether another fires depends on the state after it).

**Exactness contract** (what the journal's replay and the node rely on; tested in
``tests/test_timeline_batch.py`` and, randomly, ``tests/test_timeline_batch_properties.py``,
one batch of N inputs against N batches of one): the same final ``Timeline.state_dict()`` and
tracker (belief bit for bit, recommendation); per input, the EventRejected raised (type and
text), ``duplicate``, ``scheduled``, ``reordered``, ``timeouts``, ``rejected`` and
``rejected_restored`` (the commits happen at the same inputs, with the same reasons); the
counters ``duplicates``, ``reorders``, ``too_old``, ``too_new``; the same ``committed``
records in the same order (so the same rider trips); and the same published outputs: the node
publishes once per batch from ``merged``, whose flags say True wherever the inputs' own do.
``BatchResult.outputs`` (with a request) is bit for bit what ``Timeline.outputs`` reads right
after the batch for the merged flags, whether the last input's engine call read it or not.

**Not per input** (say so to whoever reads them): ``outcome`` -- a rewind's change (state
before the first entry put off against the state after the rewind, the test a late event
gets) is reported on the input at which the rewind happened, the last one for the final
rewind.  ``merged.outcome`` says True wherever N batches of one say it, except for changes
that cancel out bit for bit within the batch (nothing to publish then), and may say
``recommendation_due`` where an appended entry alone said none (a phase change the
comparison sees).  ``pending`` -- the entry's status at the end of the batch (a later input
may have made it fit).  ``evictions``/``evicted`` -- reported when the state is known (a
commit with nothing put off, or the end of the batch); the total equals the sum over
batches of one unless a rewind lowered the count in between (a late trip change).

**Cost.**  At most :data:`~.records.MAX_BATCH_INPUTS` inputs a call (ValueError beyond: the
node keeps the rest for its next wake-up).  Each retained entry is re-applied at most once a
batch (a partial rewind re-applies only entries that are then committed), so one batch costs
the checks of its inputs plus one refold of at most ``MAX_HISTORY_ENTRIES`` entries and of
those committed during it; a batch in which a decision timeout may fire re-applies once more
per input that may fire one.  Measured: ``benchmarks/bench_timeline_batch.py``.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

from ..engine.events import DecisionTimeout
from ..engine.text_bounds import KNOWN_IDS
from ..engine.tracker import NOTHING, OUTCOMES, EventRejected, Outcome
from ..engine.tracker_outputs import OutputRequest, TrackerOutputs, outputs_after
from .commit import commit, report_evictions
from .fold_path import append, append_and_read, recommendation_signature, refold
from .records import (
    MAX_BATCH_INPUTS,
    MAX_HISTORY_ENTRIES,
    MAX_SCHEDULED_ENTRIES,
    BatchResult,
    Committed,
    Entry,
    EventTooNew,
    EventTooOld,
    History,
    InsertResult,
    Outputs,
    Rules,
    bare,
    merge_into,
    merged_outcome,
    new_result,
    same_belief,
    time_problem,
)
from .rewind import PutOff, new_put_off, put_off, rewind
from .stamped_event import TIMEOUT_PRODUCER, StampedEvent


def insert_batch(
    h: History, rules: Rules, items: Sequence[tuple[StampedEvent, int]], request: OutputRequest | None = None
) -> BatchResult:
    """Insert ``items`` (``(event, now_ns)``, at most MAX_BATCH_INPUTS) in order, one rewind
    for the batch (see the module docstring); with ``request``, the outputs the batch made due
    (``BatchResult.outputs``), read by the last input's engine call when nothing was applied
    after it (``PutOff.read``), else by one call after the batch."""
    if len(items) > MAX_BATCH_INPUTS:
        raise ValueError(f"{len(items)} inputs in one batch: at most {MAX_BATCH_INPUTS}")
    out: list[InsertResult | EventRejected] = []
    p = new_put_off()
    last: InsertResult | None = None  # the input the final rewind is reported on
    ask: tuple[Outcome, OutputRequest] | None = None  # the last input's: what the others did, the request
    reader = len(items) - 1 if request is not None else -1
    try:
        for k, (se, now_ns) in enumerate(items):
            if k == reader and request is not None:
                ask = (_outcome_of(out) if out else NOTHING, request)
            try:
                last = _insert(h, rules, p, se, now_ns, ask)
            except EventRejected as exc:
                out.append(exc)
                continue
            out.append(last)
    finally:
        _settle(h, rules, p, last)
    if len(out) == 1 and out[0] is last:  # a batch of one: its result is the merged one
        last.trip_id = h.fold.trip_id
        merged = last
    else:
        merged = _merged(h, out)
    batch: BatchResult = bare(BatchResult)  # BatchResult(out, merged, ...) without its __init__
    batch.items, batch.merged, batch.rewinds, batch.reapplied = out, merged, p.rewinds, p.reapplied
    if request is not None and items:  # those read with the last input if still valid, else read now
        read = p.read
        got = (
            read[0]
            if read is not None and read[1] == h.applied
            else outputs_after(h.tracker, batch.merged.outcome, request)
        )
        if got is not None:
            batch.outputs = outputs_record(h, got)
    return batch


def _merged(h: History, out: list[InsertResult | EventRejected]) -> InsertResult:
    """What a batch's inputs did together (``merge_into``), its ``committed`` concatenated once
    (``merge_into``'s concatenation would grow with the batch)."""
    merged = InsertResult(trip_id=h.fold.trip_id)
    committed: list[Committed] = []
    for item in out:
        if isinstance(item, InsertResult):
            merge_into(merged, item)
            committed.extend(item.committed)
    merged.committed = tuple(committed)
    return merged


def _outcome_of(out: list[InsertResult | EventRejected]) -> Outcome:
    """What the inputs so far did, or-ed."""
    total = NOTHING
    for item in out:
        if isinstance(item, InsertResult):
            total = merged_outcome(total, item.outcome)
    return total


def outputs_record(h: History, got: TrackerOutputs) -> Outputs:
    """The tracker's outputs ``got`` (of the current state) with the timeline's own: the stamp
    of the state, the trip and decision id, each other road user's last-seen stamp (here, not
    in ``records``: the batch's last step, one module boundary pair fewer per input)."""
    fold = h.fold
    rows = None
    if got.others is not None:
        seen = fold.last_seen
        rows = [(a or "", wo, m, s, seen.get(a, 0)) for a, wo, m, s in got.others]
    return _new_tuple(Outputs, (got, h.latest_stamp_ns, fold.trip_id, fold.decisions, rows))


#: Builds a record without the NamedTuple's Python-level ``__new__`` (once per output step).
_new_tuple = tuple.__new__


def insert_one(h: History, rules: Rules, se: StampedEvent, now_ns: int) -> InsertResult:
    """A batch of one input (``insert_batch`` without its lists): its result, or the
    EventRejected it raises."""
    p = new_put_off()
    try:
        result = _insert(h, rules, p, se, now_ns)
    except BaseException:
        _settle(h, rules, p, None)
        raise
    _settle(h, rules, p, result)
    result.trip_id = h.fold.trip_id
    return result


def _settle(h: History, rules: Rules, p: PutOff, last: InsertResult | None) -> None:
    """The end of a batch, whatever happened in it: the rewind put off is made (reported on
    ``last``, the last input that did not raise), evictions reported, each input's ``pending``
    said as it is after the batch; the tracker holds the state after every entry again."""
    if p.start is not None:
        rewind(h, p, rules.max_agents, InsertResult() if last is None else last)
    if h.fold.evictions != h.reported_evictions:
        report_evictions(h, InsertResult() if last is None else last)
    for result, entry in p.placed:
        result.pending = entry.rejection


def advance(h: History, rules: Rules, now_ns: int) -> InsertResult:
    """Time passes with no input (a batch of none): scheduled events come due, decision
    timeouts fire, old entries are committed."""
    p = new_put_off()
    result = InsertResult()
    try:
        _advance(h, rules, p, now_ns, result)
    finally:
        if p.start is not None:
            rewind(h, p, rules.max_agents, result)
        if h.fold.evictions != h.reported_evictions:
            report_evictions(h, result)
    result.trip_id = h.fold.trip_id
    return result


def _insert(
    h: History, rules: Rules, p: PutOff, se: StampedEvent, now_ns: int, ask: tuple[Outcome, OutputRequest] | None = None
) -> InsertResult:
    """One input of a batch; EventTooOld / EventTooNew outside the window / bound (``ask``: what
    the batch's other inputs did and its request for its outputs, given to its last input)."""
    stamp, horizon, trip, other, producer = se.stamp_ns, h.horizon_ns, se.trip_id, se.agent_id, se.producer
    if not (  # time_problem's None said here for nearly every input (its ~90 bytecodes and a call)
        type(stamp) is int
        and now_ns - rules.window_ns <= stamp <= now_ns + rules.future_ns
        and (horizon is None or stamp >= horizon)
        and type(trip) is str
        and trip in KNOWN_IDS
        and type(other) is str
        and other in KNOWN_IDS
        and type(producer) is str
        and producer in KNOWN_IDS
    ):
        problem = time_problem(se, now_ns, horizon, rules)  # the whole test, and why
        if problem is not None:
            h.too_new += isinstance(problem, EventTooNew)
            h.too_old += isinstance(problem, EventTooOld)
            raise problem
    result = new_result()
    key = se.key()
    keys = h.keys
    # its place in the history (if not scheduled): after the last entry, one comparison (in order)
    idx = len(keys) if not keys or keys[-1] < key else bisect.bisect_left(keys, key)
    if (idx < len(keys) and keys[idx] == key) or (h.scheduled_keys and _is_scheduled(h, key)):
        h.duplicates += 1
        result.duplicate = True
        return result
    if stamp > now_ns:
        if len(h.scheduled) >= MAX_SCHEDULED_ENTRIES:
            raise EventRejected(
                f"{MAX_SCHEDULED_ENTRIES} events stamped ahead of the clock are already waiting: not kept"
            )
        idx = bisect.bisect_left(h.scheduled_keys, key)
        h.scheduled.insert(idx, Entry(se, key))
        h.scheduled_keys.insert(idx, key)
        result.scheduled = True
        _advance(h, rules, p, now_ns, result)
        return result
    entry: Entry = bare(Entry)  # Entry(se, key) without its __init__ (records.bare)
    entry.event, entry.key = se, key
    entry = _place(h, rules, p, entry, result, ask, idx)
    p.placed.append((result, entry))
    if stamp > h.latest_stamp_ns:  # max() without its call
        h.latest_stamp_ns = stamp
    _advance(h, rules, p, now_ns, result)
    return result


def _is_scheduled(h: History, key: tuple) -> bool:
    """Whether an event of ``key`` waits among those stamped ahead of the clock."""
    keys = h.scheduled_keys
    idx = bisect.bisect_left(keys, key)
    return idx < len(keys) and keys[idx] == key


def _place(
    h: History,
    rules: Rules,
    p: PutOff,
    entry: Entry,
    result: InsertResult,
    ask: tuple[Outcome, OutputRequest] | None = None,
    idx: int | None = None,
) -> Entry:
    """Put ``entry`` in its place (``idx``, its index in ``keys`` when the caller has it):
    applied at once at the end of a history with nothing put off (with ``ask``, the outputs
    read in the same engine call: ``p.read``), else put in place with its rewind put off."""
    if idx is None:
        idx = bisect.bisect_left(h.keys, entry.key)
    if idx == len(h.entries):
        if p.start is None:
            if ask is None:
                outcome = append(h, entry, rules.max_agents)
            else:
                outcome, got = append_and_read(h, entry, rules.max_agents, ask[0], ask[1])
                p.read = (got, h.applied)
            result.outcome = merged_outcome(result.outcome, outcome)
        h.entries.append(entry)  # after an entry put off: its state is computed by the rewind
        h.keys.append(entry.key)
    else:
        entry.before = h.entries[idx].before  # valid at idx <= start, where it is needed
        h.entries.insert(idx, entry)
        h.keys.insert(idx, entry.key)
        h.reorders += 1
        result.reordered = True
        put_off(h, p, idx)
    result.pending = entry.rejection
    return entry


def _advance(h: History, rules: Rules, p: PutOff, now_ns: int, result: InsertResult) -> None:
    # Each helper only when it can have work (mostly not: two calls fewer per input): something
    # stamped ahead of the clock is waiting; timeouts are on and a rewind is put off or the
    # open decision has been open that long (``_fire_timeouts`` does nothing otherwise).
    if h.scheduled:
        _apply_due(h, rules, p, now_ns, result)
    opened = h.fold.open_ns
    if rules.timeout_ns and (p.start is not None or (opened is not None and now_ns >= opened + rules.timeout_ns)):
        _fire_timeouts(h, rules, p, now_ns, result)
    horizon = now_ns - rules.window_ns
    if h.horizon_ns is None or horizon > h.horizon_ns:
        h.horizon_ns = horizon
    if len(h.entries) > MAX_HISTORY_ENTRIES:  # keep the history bounded whatever the clock does
        forced = h.entries[len(h.entries) - MAX_HISTORY_ENTRIES - 1].event.stamp_ns + 1
        h.horizon_ns = max(h.horizon_ns, forced)
    commit(h, p, rules.max_agents, result)


def _apply_due(h: History, rules: Rules, p: PutOff, now_ns: int, result: InsertResult) -> None:
    """Scheduled events whose stamp the clock has reached are put in their place."""
    n = 0
    while n < len(h.scheduled) and h.scheduled[n].event.stamp_ns <= now_ns:
        n += 1
    due, h.scheduled, h.scheduled_keys = h.scheduled[:n], h.scheduled[n:], h.scheduled_keys[n:]
    for waiting in due:
        sub = InsertResult()
        _place(h, rules, p, waiting, sub)
        h.latest_stamp_ns = max(h.latest_stamp_ns, waiting.event.stamp_ns)
        result.outcome = merged_outcome(result.outcome, sub.outcome)
        result.reordered = result.reordered or sub.reordered


def _fire_timeouts(h: History, rules: Rules, p: PutOff, now_ns: int, result: InsertResult) -> None:
    """The decision timeout rule; their stamps are after the previous horizon (``timeline``)."""
    if p.start is not None:
        first = h.entries[p.start]
        assert first.before is not None
        opened = first.before.fold.open_ns  # the fold state before ``start``
        earliest = first.event.stamp_ns if opened is None else min(opened, first.event.stamp_ns)
        if not rules.timeout_ns or now_ns < earliest + rules.timeout_ns:
            return  # no decision open after the batch's entries can have timed out yet
        rewind(h, p, rules.max_agents, result)
    while (  # the tracker is asked last: a decision must have been open that long first
        rules.timeout_ns
        and h.fold.open_ns is not None
        and now_ns >= h.fold.open_ns + rules.timeout_ns
        and h.tracker.decision_open
    ):
        opened = h.fold.open_ns
        stamp = opened + rules.timeout_ns
        if h.horizon_ns is not None:
            stamp = max(stamp, h.horizon_ns)
        se = StampedEvent(
            stamp,
            DecisionTimeout(opened),
            h.fold.trip_id,
            h.tracker.agent or "",
            TIMEOUT_PRODUCER,
            "decision_timeout_s",
        )
        key = se.key()
        idx = bisect.bisect_left(h.keys, key)
        if idx < len(h.keys) and h.keys[idx] == key:
            break  # already there (and void): nothing more to do
        fired = h.fold.timeouts
        result.outcome = merged_outcome(result.outcome, _place_now(h, rules, Entry(se, key), idx))
        result.timeouts += h.fold.timeouts - fired
        if h.fold.timeouts == fired:
            break


def _place_now(h: History, rules: Rules, entry: Entry, idx: int) -> Outcome:
    """Put a timeout entry at ``idx`` and re-apply from it at once (nothing is put off here);
    what it changed."""
    if idx == len(h.entries):
        h.entries.append(entry)
        h.keys.append(entry.key)
        return append(h, entry, rules.max_agents)
    belief, signature = h.tracker.belief, recommendation_signature(h)
    entry.before = h.entries[idx].before
    h.entries.insert(idx, entry)
    h.keys.insert(idx, entry.key)
    refold(h, idx, None, rules.max_agents)
    h.reorders += 1
    return OUTCOMES[not same_belief(belief, h.tracker.belief), signature != recommendation_signature(h)]
