"""What the timeline keeps per event (:class:`_Entry`), what one call reports
(:class:`InsertResult`) and the two time rejections (:class:`EventTooOld`, :class:`EventTooNew`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from .stamped_event import StampedEvent
from .tracker import EventRejected, Outcome


class EventTooOld(EventRejected):
    """Stamped before the reorder horizon: it can no longer be put in its place."""


class EventTooNew(EventRejected):
    """Stamped further ahead of the receiver's clock than ``max_future_s``."""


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
