"""Stamped events applied in time order: reorder window, exact rewind, duplicates, timeouts, trips.

robot_localization keeps a history of measurements and filter states and, when a measurement
arrives late, rewinds to the state before its stamp and re-filters the later ones
(``history_length``, ``smooth_lagged_data``).  This does the same for interaction events,
and exactly: the final state is a deterministic fold over the events sorted by
:meth:`StampedEvent.key`, so any arrival order within the window gives the same belief, bit
for bit on one machine, as in-order arrival.

Rules (all times are nanoseconds of the stamps' clock; ``now_ns`` is the receiver's clock):

* **Window.**  The horizon is ``max over calls of (now_ns - reorder_window)``.  An event
  stamped before the horizon is rejected (:class:`EventTooOld`, naming its age); entries
  stamped before it are committed into the base state and can no longer be rewound.
* **Protocol.**  An event that does not fit the protocol at its place in time (e.g. a
  scooter action before its contributor) is held, not applied, while it is in the window: a
  late event may still make it fit.  It is reported as rejected when it is committed.
* **Duplicates.**  Same key (stamp, kind, producer, agent, trip, content) = the same event:
  dropped and counted.
* **Decision timeout.**  When ``now_ns`` passes ``opened + decision_timeout`` with that
  decision still open, a :class:`DecisionTimeout` entry is inserted at that stamp: the
  scooter action is marginalised (``BeliefTracker.close_unknown``).  A real scooter action
  stamped before it, arriving within the window, still wins (the timeout then does nothing).
* **Clock skew.**  An event stamped more than ``max_future_s`` after ``now_ns`` is rejected
  (:class:`EventTooNew`, naming its lead).  One stamped after ``now_ns`` but within the bound
  is *scheduled*: kept aside, not applied, until ``now_ns`` reaches its stamp, so nothing
  stamped ahead can change the outputs of events before it, and :attr:`Timeline.latest_stamp_ns`
  (the header stamp of the outputs) is never ahead of the clock.
* **Bounded history.**  At most :data:`MAX_HISTORY_ENTRIES` entries are kept for rewinding
  (beyond, the oldest are committed early: the horizon moves past them) and at most
  :data:`MAX_SCHEDULED_ENTRIES` scheduled ones (beyond, an event stamped ahead is rejected).
* **Trips.**  An event naming a trip id other than the current one starts a new trip from
  the prior (every agent forgotten); the old trip is ended and its later events are
  rejected (the last ``fold_state.ENDED_TRIPS_KEPT`` ended trips are remembered).  An empty
  trip id means "the current trip".
* **Riders.**  A trip's rider is fixed by its first event (``StampedEvent.rider_id``; ""
  = the current trip's); an event naming another rider within the trip is rejected.  With
  :attr:`Timeline.trip_models` set, a trip of a rider runs on the model it answers (the
  rider's personalised CPDs); None = every trip on the tracker's own model.
* **Agents.**  Each event that names an agent (contributor, other's action, scooter action)
  focuses that agent's wO; at most ``max_agents`` are tracked, the least recently seen (by
  stamp) being evicted first (never the focused one).  Per-agent state is changed in place and
  rewound (``agent_table``), never copied per event.

A wake-up's inputs go in together through :meth:`Timeline.insert_batch`: one rewind for
the batch, the same result as inserting them one by one (:mod:`.timeline_batch`).

What happens when entries pass the horizon (committed: the listener told, rejections
reported, journals trimmed) is in :mod:`.timeline_commit`.  Persistence (``state_dict`` /
``load_state``, strict) is in :mod:`.timeline_state`; the
stamped event and its checked JSON form in :mod:`.stamped_event`; the fold's own state in
:mod:`.fold_state`.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from typing import Any

from .events import DecisionTimeout
from .fold_rules import apply_event
from .fold_state import FoldState
from .stamped_event import KIND_RANK, TIMEOUT_PRODUCER, StampedEvent
from .timeline_batch import BatchResult, Deferral, insert_batch
from .timeline_commit import commit, forget_journal, report_evictions, tell_committed
from .timeline_entries import (
    MAX_HISTORY_ENTRIES,
    EventTooNew,
    EventTooOld,
    InsertResult,
    _Entry,
    merged_outcome,
    same_belief,
    time_problem,
)
from .tracker import BeliefTracker, EventRejected, Outcome

__all__ = [
    "DEFAULT_MAX_FUTURE_S",
    "KIND_RANK",
    "MAX_HISTORY_ENTRIES",
    "MAX_SCHEDULED_ENTRIES",
    "TIMEOUT_PRODUCER",
    "EventTooNew",
    "EventTooOld",
    "InsertResult",
    "StampedEvent",
    "Timeline",
]

#: Default bound on how far ahead of the receiver's clock a stamp may be (s): see docs/node.md.
DEFAULT_MAX_FUTURE_S = 0.5
#: Most events kept aside because they are stamped ahead of the clock.
MAX_SCHEDULED_ENTRIES = 1024


class Timeline:
    """The history around a BeliefTracker; ``tracker`` always holds the state after every
    applied entry (every entry stamped at or before the clock)."""

    def __init__(
        self,
        tracker: BeliefTracker,
        reorder_window_s: float = 0.1,
        decision_timeout_s: float = 10.0,
        max_agents: int = 8,
        max_future_s: float = DEFAULT_MAX_FUTURE_S,
    ):
        self.tracker = tracker
        self.future_ns = int(round(DEFAULT_MAX_FUTURE_S * 1e9))
        self.configure(reorder_window_s, decision_timeout_s, max_agents, max_future_s)
        self.horizon_ns: int | None = None
        self.duplicates = self.reorders = self.too_old = self.too_new = 0
        #: Entries applied by this object, appended or re-applied: the work of the rewinds.
        self.applied = 0
        #: Clock reading (ns) a checkpoint is checked against by :meth:`load_state` when it is
        #: not given one (the node sets it before restoring); None = not checked.
        self.restore_now_ns: int | None = None
        #: Set by :meth:`insert_batch` while it puts its rewinds off (:mod:`.timeline_batch`).
        self._deferral: Deferral | None = None
        #: The model of a rider's trip (:class:`~.fold_rules.TripModels`); None = the tracker's.
        self.trip_models: Any = None
        #: Called with every applied entry once it is committed (final: no rewind can change
        #: it), in order, with the fold state and the trip's model after it: ``(se, fold, compiled)``.
        self.commit_listener: Any = None
        #: The node's record of the committed part of the current trip (``to_dict()`` goes into
        #: checkpoints as ``timeline.rider_trip``); what a restore read: (that record, unchecked,
        #: and the trip id, rider id and model of the checkpoint's base state).
        self.rider_trip: Any = None
        self.restored_rider_trip: Any = None
        self._reset_history()

    def configure(
        self, reorder_window_s: float, decision_timeout_s: float, max_agents: int, max_future_s: float | None = None
    ) -> None:
        """Change the rules (``max_future_s`` None = keep it)."""
        if max_future_s is None:
            max_future_s = self.future_ns / 1e9
        if not reorder_window_s >= 0 or not decision_timeout_s >= 0 or max_agents < 1 or not max_future_s >= 0:
            raise ValueError("reorder_window_s, decision_timeout_s, max_future_s must be >= 0 and max_agents >= 1")
        self.window_ns = int(round(reorder_window_s * 1e9))
        self.timeout_ns = int(round(decision_timeout_s * 1e9))
        self.max_agents = int(max_agents)
        self.future_ns = int(round(max_future_s * 1e9))

    def _reset_history(self) -> None:
        self.fold = FoldState()
        self.entries: list[_Entry] = []
        self.keys: list[tuple] = []
        self.scheduled: list[_Entry] = []  # stamped ahead of the clock, in key order
        self.scheduled_keys: list[tuple] = []
        self._reported_evictions = 0
        #: Largest stamp applied (0 before any): the time of the state the outputs describe.
        self.latest_stamp_ns = 0

    def reset(self) -> None:
        """Back to the prior; every stamp-derived state dropped (history, scheduled events,
        trip, decisions, last seen, latest stamp).  The horizon is the clock's, not the
        stamps': it is kept (older stamps stay too old)."""
        self.tracker.reset()
        self._reset_history()

    # -- queries ------------------------------------------------------------------------
    @property
    def trip_id(self) -> str:
        return self.fold.trip_id

    @property
    def decision_id(self) -> int:
        """Id of the open (or the last) decision; 0 before the first."""
        return self.fold.decisions

    @property
    def decision_opened_ns(self) -> int | None:
        return self.fold.open_ns

    @property
    def pending(self) -> int:
        return sum(1 for e in self.entries if e.rejection is not None and not e.rejection.startswith("void"))

    def last_seen(self) -> dict[str, int]:
        return dict(self.fold.last_seen)

    # -- the fold -----------------------------------------------------------------------
    def _snapshot(self) -> tuple:
        return (self.tracker.snapshot(), self.fold, self.fold.last_seen.mark())

    def _restore(self, snap: tuple) -> None:
        self.tracker.restore(snap[0])
        self.fold = snap[1]
        self.fold.last_seen.undo_to(snap[2])

    def _apply(self, se: StampedEvent) -> Outcome:
        """Apply one entry at the end of the fold; EventRejected leaves the caller to restore."""
        self.applied += 1
        self.fold, outcome = apply_event(self.tracker, self.fold, se, self.max_agents, self.trip_models)
        return outcome

    def _refold(self, start: int, stop: int | None = None) -> None:
        """Re-apply entries[start:stop] from the state before entries[start] (``stop``: the
        state is then the one before entries[stop], recorded there)."""
        before = self.entries[start].before
        assert before is not None, "every retained entry records the state before it"
        self._restore(before)
        for entry in self.entries[start:stop]:
            entry.before = self._snapshot()
            try:
                self._apply(entry.event)
                entry.rejection = None
            except EventRejected as exc:
                self._restore(entry.before)
                entry.rejection = str(exc)
        if stop is not None and stop < len(self.entries):
            self.entries[stop].before = self._snapshot()

    # -- input --------------------------------------------------------------------------
    def insert(self, se: StampedEvent, now_ns: int) -> InsertResult:
        """Put ``se`` in its place in time; EventTooOld / EventTooNew outside the window / bound."""
        self._check_time(se, now_ns)
        result = InsertResult()
        key = se.key()
        if self._is_duplicate(key):
            self.duplicates += 1
            result.duplicate = True
            return result
        if se.stamp_ns > now_ns:
            if len(self.scheduled) >= MAX_SCHEDULED_ENTRIES:
                raise EventRejected(
                    f"{MAX_SCHEDULED_ENTRIES} events stamped ahead of the clock are already waiting: not kept"
                )
            idx = bisect.bisect_left(self.scheduled_keys, key)
            self.scheduled.insert(idx, _Entry(se, key))
            self.scheduled_keys.insert(idx, key)
            result.scheduled = True
            self._advance(now_ns, result)
            return result
        entry = self._place(se, key, bisect.bisect_left(self.keys, key), result)
        if self._deferral is not None:
            self._deferral.placed.append((result, entry))
        self.latest_stamp_ns = max(self.latest_stamp_ns, se.stamp_ns)
        self._advance(now_ns, result)
        result.pending = entry.rejection  # a timeout fired just now may have made it fit
        return result

    def _check_time(self, se: StampedEvent, now_ns: int) -> None:
        """Identities within their bounds, then the stamp within the window and max_future_s."""
        problem = time_problem(se, now_ns, self.horizon_ns, self.window_ns, self.future_ns)
        if problem is not None:
            self.too_new += isinstance(problem, EventTooNew)
            self.too_old += isinstance(problem, EventTooOld)
            raise problem

    def _is_duplicate(self, key: tuple) -> bool:
        for keys in (self.keys, self.scheduled_keys):
            idx = bisect.bisect_left(keys, key)
            if idx < len(keys) and keys[idx] == key:
                return True
        return False

    def insert_batch(self, items: Sequence[tuple[StampedEvent, int]]) -> BatchResult:
        """One wake-up's inputs: as ``insert`` for each in order (the same final state and
        rejections), with one rewind for the batch and the outputs reported once (:mod:`.timeline_batch`)."""
        return insert_batch(self, items)

    def advance(self, now_ns: int) -> InsertResult:
        """Let time pass with no input: scheduled events come due, decision timeouts fire,
        old entries are committed."""
        result = InsertResult()
        self._advance(now_ns, result)
        return result

    def _place(self, se: StampedEvent, key: tuple, idx: int, result: InsertResult, restored: bool = False) -> _Entry:
        if self._deferral is not None:  # in a batch: the rewind is put off (timeline_batch.py)
            deferred = self._deferral.place(self, se, key, idx, result, restored)
            if deferred is not None:
                return deferred
        before_belief, before_rec = self.tracker.belief, self._rec_signature()
        entry = _Entry(se, key, restored)
        if idx == len(self.entries):
            entry.before = self._snapshot()
            try:
                result.outcome = merged_outcome(result.outcome, self._apply(se))
            except EventRejected as exc:
                self._restore(entry.before)
                entry.rejection = str(exc)
            self.entries.append(entry)
            self.keys.append(key)
        else:
            entry.before = self.entries[idx].before
            self.entries.insert(idx, entry)
            self.keys.insert(idx, key)
            self._refold(idx)
            self.reorders += 1
            result.reordered = True
            changed = Outcome(not same_belief(before_belief, self.tracker.belief), before_rec != self._rec_signature())
            result.outcome = merged_outcome(result.outcome, changed)
        result.pending = entry.rejection
        return entry

    def _rec_signature(self) -> tuple:
        """What the recommendation is a function of (objective and cost aside): compared instead
        of computing it twice per rewind."""
        tr = self.tracker
        return (tr.belief.wt.tobytes(), tr.belief.wo.tobytes(), tr.intention, tr.phase, self.fold.decisions, tr.agent)

    def _advance(self, now_ns: int, result: InsertResult) -> None:
        self._apply_due(now_ns, result)
        self._fire_timeouts(now_ns, result)
        horizon = now_ns - self.window_ns
        if self.horizon_ns is None or horizon > self.horizon_ns:
            self.horizon_ns = horizon
        if len(self.entries) > MAX_HISTORY_ENTRIES:  # keep the history bounded whatever the clock does
            forced = self.entries[len(self.entries) - MAX_HISTORY_ENTRIES - 1].event.stamp_ns + 1
            self.horizon_ns = max(self.horizon_ns, forced)
        self._commit(result)

    def _apply_due(self, now_ns: int, result: InsertResult) -> None:
        """Scheduled events whose stamp the clock has reached are put in their place."""
        n = 0
        while n < len(self.scheduled) and self.scheduled[n].event.stamp_ns <= now_ns:
            n += 1
        due, self.scheduled, self.scheduled_keys = self.scheduled[:n], self.scheduled[n:], self.scheduled_keys[n:]
        for entry in due:
            sub = InsertResult()
            self._place(entry.event, entry.key, bisect.bisect_left(self.keys, entry.key), sub, entry.restored)
            self.latest_stamp_ns = max(self.latest_stamp_ns, entry.event.stamp_ns)
            result.outcome = merged_outcome(result.outcome, sub.outcome)
            result.reordered = result.reordered or sub.reordered

    def _fire_timeouts(self, now_ns: int, result: InsertResult) -> None:
        # Their stamps are after the previous horizon (see module docstring).
        if self._deferral is not None:  # rewinds first, when one may fire (timeline_batch.py)
            self._deferral.fire_timeouts(self, now_ns, result)
            return
        while (
            self.timeout_ns
            and self.tracker.decision_open
            and self.fold.open_ns is not None
            and now_ns >= self.fold.open_ns + self.timeout_ns
        ):
            opened = self.fold.open_ns
            stamp = opened + self.timeout_ns
            if self.horizon_ns is not None:
                stamp = max(stamp, self.horizon_ns)
            se = StampedEvent(
                stamp,
                DecisionTimeout(opened),
                self.fold.trip_id,
                self.tracker.agent or "",
                TIMEOUT_PRODUCER,
                "decision_timeout_s",
            )
            key = se.key()
            idx = bisect.bisect_left(self.keys, key)
            if idx < len(self.keys) and self.keys[idx] == key:
                break  # already there (and void): nothing more to do
            before = self.fold.timeouts
            sub = InsertResult()
            self._place(se, key, idx, sub)
            result.outcome = merged_outcome(result.outcome, sub.outcome)
            result.timeouts += self.fold.timeouts - before
            if self.fold.timeouts == before:
                break

    # -- the commit path (timeline_commit.py) -----------------------------------------
    _commit = commit
    _report_evictions = report_evictions
    _tell_committed = tell_committed
    _forget_journal = forget_journal

    # -- persistence (timeline_state.py) -----------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything a restart needs to stay exact (see :func:`.timeline_state.state_dict`)."""
        from .timeline_state import state_dict

        return state_dict(self)

    def load_state(self, state: dict[str, Any], where: str = "checkpoint", now_ns: int | None = None) -> None:
        """Restore base state and history, re-applying the history (exact).

        Strict: every field at every level is checked (types, ranges, identities, stamps within
        ``max_future_s`` of ``now_ns``, or of :attr:`restore_now_ns` when not given); anything
        wrong raises :class:`~.checkpoint.CheckpointError` with one line, and the timeline is
        then back at the prior with no history."""
        from .timeline_state import load_state

        load_state(self, state, where, self.restore_now_ns if now_ns is None else now_ns)
