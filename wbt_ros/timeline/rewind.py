"""The rewind a batch puts off (:class:`PutOff`), and making it (:func:`rewind`).

While a batch is inserted, an entry that lands before later ones is put in its place but not
re-applied, and neither is anything after it (``start``: the earliest such index); the tracker
still holds the state before ``start`` and nothing reads it until the rewind is made: at the end
of the batch, before a commit reaches ``start`` (only the entries committed), or before a
decision timeout may fire (``insertion``).  A :class:`PutOff` is local to one batch: it is
created by ``insertion.insert_batch`` and passed to the functions that need it, never stored.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..engine.belief import Belief
from ..engine.tracker import OUTCOMES
from ..engine.tracker_outputs import TrackerOutputs
from .fold_path import recommendation_signature, refold
from .records import Entry, History, InsertResult, bare, merged_outcome, same_belief


@dataclass
class PutOff:
    """The rewind one batch puts off, what its rewinds cost, and the outputs its last input read
    (one per batch, so one per input for the node: built by :func:`new_put_off`, not slotted)."""

    #: Earliest entry not re-applied since an entry was put at or before it (None = the
    #: tracker holds the state after every entry).
    start: int | None = None
    belief: Belief | None = None  # the state when the first entry was put off
    signature: tuple = ()
    #: Each input's entry, for its ``pending`` once the batch is re-applied.
    placed: list[tuple[InsertResult, Entry]] = field(default_factory=list)
    rewinds: int = 0
    reapplied: int = 0
    #: The outputs the batch's last input read in the engine call that appended it (asked for:
    #: ``insertion.insert_batch``) and ``History.applied`` right after; None = not read (put
    #: off, a duplicate, scheduled, outside the window).  They are the batch's if nothing was
    #: applied since: every change of the tracker in a batch is an entry applied, and only an
    #: entry applied adds to the batch's outcome, so the flags they were read for are the merged ones.
    read: tuple[TrackerOutputs | None, int] | None = None


def new_put_off() -> PutOff:
    """A fresh ``PutOff()`` without its dataclass ``__init__`` (``records.bare``)."""
    p: PutOff = bare(PutOff)
    p.placed = []
    return p


def put_off(h: History, p: PutOff, idx: int) -> None:
    """An entry was put at ``idx`` before later ones: the rewind starts there at the latest."""
    if p.start is None:
        p.start, p.belief, p.signature = idx, h.tracker.belief, recommendation_signature(h)
    else:
        p.start = min(p.start, idx)


def rewind(h: History, p: PutOff, max_agents: int, result: InsertResult, stop: int | None = None) -> None:
    """Re-apply the entries from ``start`` (to ``stop`` only: those a commit is about to take);
    once all are, what the rewind changed goes into ``result.outcome``."""
    if p.start is None:
        return
    end = len(h.entries) if stop is None else min(stop, len(h.entries))
    p.rewinds += 1
    refold(h, p.start, end, max_agents)
    p.reapplied += end - p.start
    if end < len(h.entries):
        p.start = end  # the state before entries[end] was recorded there
        return
    p.start = None
    assert p.belief is not None
    changed = OUTCOMES[not same_belief(p.belief, h.tracker.belief), p.signature != recommendation_signature(h)]
    result.outcome = merged_outcome(result.outcome, changed)


def before_commit(h: History, p: PutOff, n: int, max_agents: int, result: InsertResult) -> None:
    """Before ``entries[:n]`` are committed: re-apply those put off; shift ``start``."""
    if p.start is None:
        return
    if n > p.start:
        rewind(h, p, max_agents, result, stop=n)
    if p.start is not None:
        p.start -= n
