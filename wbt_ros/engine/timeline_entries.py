"""What the timeline keeps per event (:class:`_Entry`), what one call reports
(:class:`InsertResult`, :func:`merged_outcome`) and the two time rejections
(:class:`EventTooOld`, :class:`EventTooNew`, said by :func:`time_problem`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .belief import Belief
from .stamped_event import StampedEvent
from .text_bounds import identity_problem
from .tracker import EventRejected, Outcome

#: Most entries kept for rewinding (the reorder window's events; more are committed early).
MAX_HISTORY_ENTRIES = 4096


class EventTooOld(EventRejected):
    """Stamped before the reorder horizon: it can no longer be put in its place."""


class EventTooNew(EventRejected):
    """Stamped further ahead of the receiver's clock than ``max_future_s``."""


def time_problem(
    se: StampedEvent, now_ns: int, horizon_ns: int | None, window_ns: int, future_ns: int
) -> EventRejected | None:
    """Why ``se`` cannot be put in order at ``now_ns`` (identities out of bounds, a stamp that is
    not an integer, too new, too old), or None; the timeline counts and raises it."""
    for name, value in (("trip_id", se.trip_id), ("other_id", se.agent_id), ("producer", se.producer)):
        problem = identity_problem(value, name)
        if problem:
            return EventRejected(problem)
    if not isinstance(se.stamp_ns, int) or isinstance(se.stamp_ns, bool):
        return EventRejected(f"stamp {se.stamp_ns!r} is not an integer number of nanoseconds")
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


class _Entry:
    __slots__ = ("event", "key", "before", "rejection", "restored")

    def __init__(self, event: StampedEvent, key: tuple, restored: bool = False):
        self.event, self.key = event, key
        self.before: tuple | None = None  # (tracker snapshot, fold, fold.last_seen mark) before this entry
        self.rejection: str | None = None  # why it does not fit (None = applied)
        self.restored = restored  # came from a checkpoint (not inserted by this process)


@dataclass
class InsertResult:
    """What one call did, for the caller to publish and report."""

    outcome: Outcome = Outcome(False, False)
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


def merged_outcome(a: Outcome, b: Outcome) -> Outcome:
    """What two steps did together (each flag or-ed)."""
    return Outcome(a.belief_changed or b.belief_changed, a.recommendation_due or b.recommendation_due)


def same_belief(a: Belief, b: Belief) -> bool:
    """Bit for bit (the test a rewind uses to say whether the belief changed)."""
    return a is b or (np.array_equal(a.wt, b.wt) and np.array_equal(a.wo, b.wo))
