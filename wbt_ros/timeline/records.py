"""The timeline's data, as named records: the rules, what it keeps per event (:class:`Entry`,
with the state before it, :class:`Before`), the whole history (:class:`History`), what one
call reports (:class:`InsertResult`, :class:`BatchResult`, :class:`Committed`) and the two
time rejections (:class:`EventTooOld`, :class:`EventTooNew`, said by :func:`time_problem`).
``OutputRequest`` is the engine's (``engine.tracker_outputs``), exported by the package for the node.

Every helper of the package is a function over these records (``fold_path``, ``commit``,
``insertion``, ``state``); :class:`~.timeline.Timeline` holds one :class:`History` and its
:class:`Rules`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ..engine.belief import Belief
from ..engine.kernels import CompiledModel
from ..engine.text_bounds import KNOWN_IDS, identities_problem
from ..engine.tracker import NOTHING, OUTCOMES, BeliefTracker, EventRejected, Outcome, TrackerSnapshot
from ..engine.tracker_outputs import TrackerOutputs
from .fold_rules import TripModels
from .fold_state import FoldState
from .stamped_event import StampedEvent

#: Most entries kept for rewinding (the reorder window's events; more are committed early).
MAX_HISTORY_ENTRIES = 4096
#: Most events kept aside because they are stamped ahead of the clock.
MAX_SCHEDULED_ENTRIES = 1024
#: Most inputs one batch takes (the node keeps the rest for its next wake-up, so a burst cannot
#: starve the executor).
MAX_BATCH_INPUTS = 512
#: Evictions one result lists (``InsertResult.evictions`` counts them all).
EVICTIONS_LISTED = 16


class EventTooOld(EventRejected):
    """Stamped before the reorder horizon: it can no longer be put in its place."""


class EventTooNew(EventRejected):
    """Stamped further ahead of the receiver's clock than ``max_future_s``."""


class Rules(NamedTuple):
    """The timeline's parameters, in nanoseconds (``Timeline.configure`` takes seconds)."""

    window_ns: int
    timeout_ns: int
    max_agents: int
    future_ns: int


class Before(NamedTuple):
    """The state before an entry: the tracker's, the fold state and the point of
    ``fold.last_seen``'s journal (both journaled tables are rewound to their marks)."""

    tracker: TrackerSnapshot
    fold: FoldState
    seen_mark: int


@dataclass
class Entry:
    """One event of the history (or of the scheduled list).  Not slotted: its defaults are class
    attributes, so the insert path builds one with :func:`bare` and two stores (``insertion``),
    without the dataclass ``__init__``'s Python-level call of five stores."""

    event: StampedEvent
    key: tuple
    #: The state before this entry (None: not computed yet, behind a rewind put off).
    before: Before | None = None
    #: Why it does not fit (None = applied; "void..." = a timeout with nothing to close).
    rejection: str | None = None
    #: Came from a checkpoint (not inserted by this process).
    restored: bool = False


class Committed(NamedTuple):
    """An applied entry that became final (the horizon passed it), with the fold state and the
    trip's model after it: what the node's rider layer records a trip from."""

    event: StampedEvent
    fold: FoldState
    compiled: CompiledModel


class RestoredTrip(NamedTuple):
    """What a checkpoint says of the rider layer's record of its base state's trip: the record
    (``timeline.rider_trip``, unchecked, None if absent) and the trip id, rider id and model of
    the base state, handed to the trip-model provider before the history is re-applied."""

    doc: Any
    trip_id: str
    rider_id: str | None
    compiled: CompiledModel


class Outputs(NamedTuple):
    """What the node publishes after a timeline call, read in one call (``Timeline.outputs``):
    the tracker's values (None where not asked for), the stamp of the state they describe
    (``latest_stamp_ns``), the trip and decision id, and the other road users as the
    BeliefState message lists them: (id, "" for the default one; P(wO); mean; sd; last seen, ns, 0 = never)."""

    tracker: TrackerOutputs
    stamp_ns: int
    trip_id: str
    decision_id: int
    others: list[tuple[str, np.ndarray, float, float, int]] | None


@dataclass(slots=True)
class History:
    """Everything the timeline keeps besides its rules: the tracker (always the state after
    every applied entry), the fold state, the history and the scheduled events (each in key
    order, with their keys alongside for bisecting), the horizon and the counters."""

    tracker: BeliefTracker
    models: TripModels | None = None
    fold: FoldState = field(default_factory=FoldState)
    entries: list[Entry] = field(default_factory=list)
    keys: list[tuple] = field(default_factory=list)
    scheduled: list[Entry] = field(default_factory=list)
    scheduled_keys: list[tuple] = field(default_factory=list)
    horizon_ns: int | None = None
    #: Largest stamp applied (0 before any): the time of the state the outputs describe.
    latest_stamp_ns: int = 0
    duplicates: int = 0
    reorders: int = 0
    too_old: int = 0
    too_new: int = 0
    #: Entries applied, appended or re-applied: the work of the rewinds.
    applied: int = 0
    reported_evictions: int = 0


@dataclass
class InsertResult:
    """What one input (or one ``advance``) did, for the caller to publish and report (one per
    input: built by :func:`new_result`, hence not slotted)."""

    outcome: Outcome = NOTHING
    duplicate: bool = False
    reordered: bool = False  # inserted before later entries (a rewind)
    scheduled: bool = False  # stamped ahead of the clock: kept aside until the clock gets there
    pending: str | None = None  # held: does not fit the protocol at its place (yet)
    rejected: list = field(default_factory=list)  # (StampedEvent, reason): final rejections committed now
    #: how many of ``rejected`` were restored from a checkpoint (not inserted by this process)
    rejected_restored: int = 0
    timeouts: int = 0  # decisions closed by the timeout rule in this call
    evicted: list = field(default_factory=list)  # (agent, stamp_ns) newly evicted (the last few)
    evictions: int = 0  # how many were evicted in this call (``evicted`` lists at most the last 16)
    #: Applied entries committed by this call, in order (the rider layer records trips from them).
    committed: tuple[Committed, ...] = ()
    #: The current trip once the call is done (set on the result a call returns as its whole:
    #: ``insert``'s, ``advance``'s, ``insert_batch``'s ``merged``), so its reader need not ask.
    trip_id: str = ""


@dataclass
class BatchResult:
    """Per input: its InsertResult, or the EventRejected it raised (too old, too new, ...);
    ``merged``: what the whole batch changed and committed, for one publish; ``rewinds`` and
    ``reapplied``: how many rewinds the batch made, and how many entries they re-applied (not
    slotted: ``insertion`` builds one with :func:`bare`, ``outputs`` then read from the class)."""

    items: list[InsertResult | EventRejected] = field(default_factory=list)
    merged: InsertResult = field(default_factory=InsertResult)
    rewinds: int = 0
    reapplied: int = 0
    #: What the batch made due, as read right after it (``insert_batch(items, request)``: by
    #: the engine call that applied its last input when it could; None = not asked for, or
    #: nothing due).
    outputs: Outputs | None = None


#: ``object.__new__``: a record of this module without its dataclass ``__init__`` (a Python-level
#: call storing every field, ~0.3 µs; once per input for ``InsertResult``, ``Entry``,
#: ``BatchResult`` and ``rewind.PutOff``): the fields left unset read their defaults from the
#: class, which is why those four are not slotted.  Only for fields whose default is immutable:
#: a list default (``default_factory``) is stored by the builder.
bare: Callable[[type], Any] = object.__new__


def new_result() -> InsertResult:
    """A fresh ``InsertResult()`` (every field its default), built with :func:`bare`."""
    result: InsertResult = bare(InsertResult)
    result.rejected = []
    result.evicted = []
    return result


#: The identities of an input the timeline checks, in the order they are checked.
_IDENTITY_NAMES = ("trip_id", "other_id", "producer")


def time_problem(se: StampedEvent, now_ns: int, horizon_ns: int | None, rules: Rules) -> EventRejected | None:
    """Why ``se`` cannot be put in order at ``now_ns`` (identities out of bounds, a stamp that is
    not an integer, too new, too old), or None; the caller counts and raises it."""
    trip, other, producer, known = se.trip_id, se.agent_id, se.producer, KNOWN_IDS
    if not (
        type(trip) is str
        and trip in known
        and type(other) is str
        and other in known
        and type(producer) is str
        and producer in known
    ):  # ids seen before are valid (text_bounds.KNOWN_IDS): checked only when one is new
        problem = identities_problem((trip, other, producer), _IDENTITY_NAMES)
        if problem:
            return EventRejected(problem)
    if not isinstance(se.stamp_ns, int) or isinstance(se.stamp_ns, bool):
        return EventRejected(f"stamp {se.stamp_ns!r} is not an integer number of nanoseconds")
    window_ns, future_ns = rules.window_ns, rules.future_ns
    if se.stamp_ns > now_ns + future_ns:
        return EventTooNew(
            f"stamped {(se.stamp_ns - now_ns) / 1e9:.3f} s after now, beyond max_future_s "
            f"({future_ns / 1e9:g} s): the producer's clock is ahead of this node's"
        )
    limit = now_ns - window_ns if horizon_ns is None else max(horizon_ns, now_ns - window_ns)
    if se.stamp_ns >= limit:
        return None
    if se.stamp_ns >= now_ns - window_ns:  # the horizon ran ahead: the history was full
        return EventTooOld(
            f"stamped {(now_ns - se.stamp_ns) / 1e9:.3f} s before now, before events committed early "
            f"(the history holds at most {MAX_HISTORY_ENTRIES} events): too late to put in order"
        )
    return EventTooOld(
        f"stamped {(now_ns - se.stamp_ns) / 1e9:.3f} s before now, older than the reorder window "
        f"({window_ns / 1e9:g} s): too late to put in order"
    )


def merged_outcome(a: Outcome, b: Outcome) -> Outcome:
    """What two steps did together (each flag or-ed)."""
    if a is b or b is NOTHING:
        return a
    if a is NOTHING:
        return b
    return OUTCOMES[a.belief_changed or b.belief_changed, a.recommendation_due or b.recommendation_due]


def merge_into(total: InsertResult, part: InsertResult) -> None:
    """Add what ``part`` did to ``total`` (outcomes or-ed, lists concatenated, counts summed;
    ``committed`` is the caller's, concatenated once for the whole batch)."""
    total.outcome = merged_outcome(total.outcome, part.outcome)
    total.reordered = total.reordered or part.reordered
    total.rejected.extend(part.rejected)
    total.rejected_restored += part.rejected_restored
    total.timeouts += part.timeouts
    total.evictions += part.evictions
    total.evicted = (total.evicted + part.evicted)[-EVICTIONS_LISTED:]


def same_belief(a: Belief, b: Belief) -> bool:
    """Equal element for element, as ``np.array_equal`` says (the test a rewind uses to say
    whether the belief changed), in ~1 µs rather than its ~6: the same object, the same bytes
    (a belief holds no NaN: every step and a checkpoint keep it finite), else the elements
    compared (-0.0 equals 0.0, as for array_equal)."""
    if a is b:
        return True
    wt, wo, other_wt, other_wo = a.wt, a.wo, b.wt, b.wo
    if wt.tobytes() == other_wt.tobytes() and wo.tobytes() == other_wo.tobytes() and wt.dtype == other_wt.dtype:
        return True
    return (
        wt.shape == other_wt.shape
        and wo.shape == other_wo.shape
        and bool((wt == other_wt).all())
        and bool((wo == other_wo).all())
    )
