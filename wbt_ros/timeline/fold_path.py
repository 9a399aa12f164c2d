"""Applying and re-applying entries: the fold over a :class:`~.records.History`.

The tracker and the fold state always describe the state after the entries applied so far;
:func:`before` records that state (cheap: beliefs are immutable, the two per-agent tables are
journaled and named by a mark), :func:`go_back` returns to one, :func:`append` applies one
entry at the end (:func:`append_and_read`: and reads the outputs of the state after it in the
same engine call) and :func:`refold` re-applies a run of entries from the state recorded
before the first (a rewind).

A *plain* entry (:func:`~.fold_rules.plain`: no trip to start, no rider to fix, no timeout)
goes to the engine with the plain entries around it in one call
(``engine.event_run.apply_run``), which records the tracker's state before each; what is the
timeline's own (decisions, evictions counted) is then read off its result
(:func:`~.fold_rules.fold_after`).  Any other entry takes :func:`~.fold_rules.apply_event`.
"""

from __future__ import annotations

from ..engine.event_run import RunResult, apply_run, apply_run_and_read
from ..engine.tracker import NOTHING, EventRejected, Outcome
from ..engine.tracker_outputs import OutputRequest, TrackerOutputs, outputs_after
from .fold_rules import FOLD_EVENTS, apply_event, fold_after, plain, plain_events
from .fold_state import FoldState
from .records import Before, Entry, History, merged_outcome
from .stamped_event import StampedEvent


def before(h: History) -> Before:
    """The current state, as the state before the next entry (``tuple.__new__``: the
    NamedTuple's generated ``__new__`` is a Python-level call, once per re-applied entry)."""
    fold = h.fold
    return _new_tuple(Before, (h.tracker.snapshot(), fold, fold.last_seen.mark()))


_new_tuple = tuple.__new__


def go_back(h: History, state: Before) -> None:
    """Back to ``state`` (only ever back in time: the journals are undone to its marks)."""
    h.tracker.restore(state.tracker)
    h.fold = state.fold
    h.fold.last_seen.undo_to(state.seen_mark)


def append(h: History, entry: Entry, max_agents: int) -> Outcome:
    """Apply ``entry`` at the end of the fold (not put in ``entries`` here): its ``before`` and
    ``rejection`` set; what it did (nothing when it does not fit: the state is then as before)."""
    fold = h.fold
    h.applied += 1
    se = entry.event
    if plain(se, fold):  # _run of one, without its loop
        done = apply_run(h.tracker, fold.last_seen, (se,), max_agents)
        entry.before = _new_tuple(Before, (done.snapshots[0], fold, done.seen_marks[0]))
        rejection = entry.rejection = done.rejections[0]
        if rejection is not None:
            return NOTHING
        h.fold = fold_after(fold, se, done.evicted.get(0) if done.evicted else None)
        return done.outcome
    entry.before = state = before(h)
    try:
        h.fold, outcome = apply_event(h.tracker, fold, se, max_agents, h.models, h.entries)
    except EventRejected as exc:
        go_back(h, state)
        entry.rejection = str(exc)
        return NOTHING
    entry.rejection = None
    return outcome


def append_and_read(
    h: History, entry: Entry, max_agents: int, prior: Outcome, request: OutputRequest
) -> tuple[Outcome, TrackerOutputs | None]:
    """:func:`append`, and the outputs of the state after it that ``prior`` (what the caller's
    step did before) and what it did make due (``outputs_after``; None = nothing due): for a
    plain entry in the one engine call that applies it (``engine.event_run.apply_run_and_read``;
    the rest is :func:`append`'s plain path, inlined: a call fewer per input), for any other (a
    trip's first event, a rider to fix) read right after it."""
    fold = h.fold
    se = entry.event
    if not plain(se, fold):
        outcome = append(h, entry, max_agents)
        return outcome, outputs_after(h.tracker, merged_outcome(prior, outcome), request)
    h.applied += 1
    done, got = apply_run_and_read(h.tracker, fold.last_seen, (se,), max_agents, prior, request)
    entry.before = _new_tuple(Before, (done.snapshots[0], fold, done.seen_marks[0]))
    rejection = entry.rejection = done.rejections[0]
    if rejection is not None:
        return NOTHING, got
    h.fold = fold_after(fold, se, done.evicted.get(0) if done.evicted else None)
    return done.outcome, got


def refold(h: History, start: int, stop: int | None, max_agents: int) -> None:
    """Re-apply ``entries[start:stop]`` from the state before ``entries[start]`` (``stop``: the
    state is then the one before ``entries[stop]``, recorded there): each run of plain entries
    in one engine call, the first one going back to that state in the same call."""
    entries = h.entries
    state = entries[start].before
    assert state is not None, "every retained entry up to a rewind records the state before it"
    end = len(entries) if stop is None else min(stop, len(entries))
    h.fold = state.fold
    _refold_from(h, start, end, max_agents, state)
    if stop is not None and stop < len(entries):
        entries[stop].before = before(h)


def _refold_from(h: History, i: int, end: int, max_agents: int, restore: Before | None) -> None:
    """Re-apply ``entries[i:end]`` from the current fold state, after going back to ``restore``
    (None: from the tracker's current state)."""
    entries = h.entries
    while i < end:
        events = plain_events(entries, i, end, h.fold)  # a run's trip and rider do not change
        if events:
            j = i + len(events)
            _run(h, entries[i:j], events, max_agents, restore)
            restore, i = None, j
            continue
        if restore is not None:
            go_back(h, restore)
            restore = None
        append(h, entries[i], max_agents)
        i += 1
    if restore is not None:
        go_back(h, restore)


def _run(h: History, run: list[Entry], events: list[StampedEvent], max_agents: int, restore: Before | None) -> Outcome:
    """Plain entries (``run``, their ``events``) applied in one engine call (after going back to
    ``restore`` when given): each entry's ``before`` and ``rejection`` set, the fold state carried
    through; what the applied ones did.  An entry after a refused one shares its ``before`` (the
    same state: the engine hands back the same snapshot), and only an event that can change the
    fold state (``FOLD_EVENTS``, or one that evicted) goes through ``fold_after``."""
    fold = h.fold
    done = apply_run(
        h.tracker, fold.last_seen, events, max_agents, None if restore is None else (restore.tracker, restore.seen_mark)
    )
    h.applied += len(run)
    evicted = done.evicted
    if evicted:  # rare: which entry evicted is looked up by index
        h.fold = _carry_evicting(fold, run, done)
        return done.outcome
    # per re-applied entry: what the last Before holds kept in locals (no attribute reads to say
    # whether it is still the state)
    before: Before | None = None
    held_snap = held_fold = None
    for entry, snap, mark, rejection in zip(run, done.snapshots, done.seen_marks, done.rejections):
        if snap is not held_snap or fold is not held_fold:
            before = _new_tuple(Before, (snap, fold, mark))
            held_snap, held_fold = snap, fold
        entry.before = before
        entry.rejection = rejection
        if rejection is None and type(entry.event.event) in FOLD_EVENTS:
            fold = fold_after(fold, entry.event, None)
    h.fold = fold
    return done.outcome


def _carry_evicting(fold: FoldState, run: list[Entry], done: RunResult) -> FoldState:
    """:func:`_run`'s loop for a run in which an event evicted road users: the fold state after
    the run (the evictions counted at the entry that made them)."""
    evicted = done.evicted
    before: Before | None = None
    for k, (entry, snap, rejection) in enumerate(zip(run, done.snapshots, done.rejections)):
        if before is None or before.tracker is not snap or before.fold is not fold:
            before = _new_tuple(Before, (snap, fold, done.seen_marks[k]))
        entry.before = before
        entry.rejection = rejection
        if rejection is None and (type(entry.event.event) in FOLD_EVENTS or k in evicted):
            fold = fold_after(fold, entry.event, evicted.get(k))
    return fold


def recommendation_signature(h: History) -> tuple:
    """What the recommendation is a function of (objective and cost aside): compared instead
    of computing it twice per rewind."""
    tr = h.tracker
    return (tr.belief.wt.tobytes(), tr.belief.wo.tobytes(), tr.intention, tr.phase, h.fold.decisions, tr.agent)
