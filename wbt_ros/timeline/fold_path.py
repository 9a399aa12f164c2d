"""Applying and re-applying entries: the fold over a :class:`~.records.History`.

The tracker and the fold state always describe the state after the entries applied so far;
:func:`before` records that state (cheap: beliefs are immutable, the two per-agent tables are
journaled and named by a mark), :func:`go_back` returns to one, :func:`apply` applies one
event at the end and :func:`refold` re-applies a run of entries from the state recorded
before the first (a rewind).
"""

from __future__ import annotations

from ..engine.tracker import EventRejected, Outcome
from .fold_rules import apply_event
from .records import Before, History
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


def apply(h: History, se: StampedEvent, max_agents: int) -> Outcome:
    """Apply one entry at the end of the fold; EventRejected leaves the caller to go back."""
    h.applied += 1
    h.fold, outcome = apply_event(h.tracker, h.fold, se, max_agents, h.models, h.entries)
    return outcome


def refold(h: History, start: int, stop: int | None, max_agents: int) -> None:
    """Re-apply ``entries[start:stop]`` from the state before ``entries[start]`` (``stop``: the
    state is then the one before ``entries[stop]``, recorded there)."""
    entries = h.entries
    state = entries[start].before
    assert state is not None, "every retained entry up to a rewind records the state before it"
    go_back(h, state)
    tracker, models = h.tracker, h.models  # the loop is the rewind's cost: before() and apply() inlined
    for entry in entries[start:stop]:
        fold = h.fold
        entry.before = state = _new_tuple(Before, (tracker.snapshot(), fold, fold.last_seen.mark()))
        h.applied += 1
        try:
            h.fold = apply_event(tracker, fold, entry.event, max_agents, models, entries)[0]
            entry.rejection = None
        except EventRejected as exc:
            go_back(h, state)
            entry.rejection = str(exc)
    if stop is not None and stop < len(entries):
        entries[stop].before = before(h)


def recommendation_signature(h: History) -> tuple:
    """What the recommendation is a function of (objective and cost aside): compared instead
    of computing it twice per rewind."""
    tr = h.tracker
    return (tr.belief.wt.tobytes(), tr.belief.wo.tobytes(), tr.intention, tr.phase, h.fold.decisions, tr.agent)
