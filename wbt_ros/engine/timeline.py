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
* **Trips.**  An event naming a trip id other than the current one starts a new trip from
  the prior (every agent forgotten); the old trip is ended and its later events are
  rejected.  An empty trip id means "the current trip".
* **Agents.**  Each event that names an agent (contributor, other's action, scooter action)
  focuses that agent's wO; at most ``max_agents`` are tracked, the least recently seen (by
  stamp) being evicted first (never the focused one).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .belief import Belief
from .checkpoint import CheckpointError
from .events import Contributor, DecisionTimeout, Event, RiderIntention, RiderReport, RobotAction, ScooterAction
from .tracker import DEFAULT_AGENT, BeliefTracker, EventRejected, Outcome

#: Tie-break between events with the same stamp: the protocol's natural order.
KIND_RANK = {Contributor: 0, RiderIntention: 1, RobotAction: 2, ScooterAction: 3, RiderReport: 4, DecisionTimeout: 5}
#: Producer name of the synthetic timeout entries.
TIMEOUT_PRODUCER = "wbt/decision_timeout"


class EventTooOld(EventRejected):
    """Stamped before the reorder horizon: it can no longer be put in its place."""


@dataclass(frozen=True)
class StampedEvent:
    """An engine event with when it happened and whom it concerns.

    ``source`` (where it came from, for messages) is not part of its identity.
    """

    stamp_ns: int
    event: Event
    trip_id: str = ""
    agent_id: str = DEFAULT_AGENT
    producer: str = ""
    source: str = field(default="", compare=False)

    def key(self) -> tuple:
        """Total order independent of arrival; equal keys = the same event (a duplicate)."""
        return (
            self.stamp_ns,
            KIND_RANK[type(self.event)],
            self.producer,
            self.agent_id,
            self.trip_id,
            repr(self.event),
        )

    def to_dict(self) -> dict[str, Any]:
        e = self.event
        d = {
            "stamp_ns": self.stamp_ns,
            "kind": type(e).__name__,
            "trip_id": self.trip_id,
            "agent_id": self.agent_id,
            "producer": self.producer,
            "source": self.source,
        }
        d.update(e.__dict__)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StampedEvent:
        kinds = {k.__name__: k for k in KIND_RANK}
        kind = kinds[d["kind"]]
        values = {f.name: d[f.name] for f in fields(kind)}
        return cls(
            int(d["stamp_ns"]),
            kind(**values),
            str(d["trip_id"]),
            str(d["agent_id"]),
            str(d["producer"]),
            str(d.get("source", "")),
        )


class _Fold:
    """Timeline state beyond the tracker's.  Treated as immutable once stored in a snapshot:
    :meth:`Timeline._apply` copies it before changing it (most events do not), so snapshots
    share it for free."""

    __slots__ = (
        "trip_id",
        "ended_trips",
        "decisions",
        "open_ns",
        "last_seen",
        "timeouts",
        "last_timeout",
        "trips",
        "evicted",
    )

    def __init__(self):
        self.trip_id = ""
        self.ended_trips: frozenset = frozenset()
        self.decisions = 0  # decision ids are 1, 2, ... over the node's life
        self.open_ns: int | None = None
        self.last_seen: dict[str, int] = {}
        self.timeouts = 0
        self.last_timeout = ""
        self.trips = 0
        self.evicted: tuple = ()  # (agent, stamp_ns) of every eviction, oldest first

    def copy(self) -> _Fold:
        f = _Fold.__new__(_Fold)
        f.trip_id, f.ended_trips, f.decisions, f.open_ns = self.trip_id, self.ended_trips, self.decisions, self.open_ns
        f.last_seen, f.timeouts, f.last_timeout = self.last_seen, self.timeouts, self.last_timeout
        f.trips, f.evicted = self.trips, self.evicted
        return f

    def to_dict(self) -> dict[str, Any]:
        return {
            "trip_id": self.trip_id,
            "ended_trips": sorted(self.ended_trips),
            "decisions": self.decisions,
            "open_ns": self.open_ns,
            "last_seen": dict(sorted(self.last_seen.items())),
            "timeouts": self.timeouts,
            "last_timeout": self.last_timeout,
            "trips": self.trips,
            "evicted": [list(x) for x in self.evicted],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> _Fold:
        f = cls()
        f.trip_id, f.ended_trips, f.decisions = str(d["trip_id"]), frozenset(d["ended_trips"]), int(d["decisions"])
        f.open_ns = None if d["open_ns"] is None else int(d["open_ns"])
        f.last_seen = {str(k): int(v) for k, v in d["last_seen"].items()}
        f.timeouts, f.last_timeout, f.trips = int(d["timeouts"]), str(d["last_timeout"]), int(d["trips"])
        f.evicted = tuple((str(a), int(s)) for a, s in d["evicted"])
        return f


class _Entry:
    __slots__ = ("event", "key", "before", "rejection")

    def __init__(self, event: StampedEvent, key: tuple):
        self.event, self.key = event, key
        self.before: tuple | None = None  # (tracker snapshot, fold) before this entry
        self.rejection: str | None = None  # why it does not fit (None = applied)


@dataclass
class InsertResult:
    """What one call did, for the caller to publish and report."""

    outcome: Outcome = Outcome(False, False)
    duplicate: bool = False
    reordered: bool = False  # inserted before later entries (a rewind)
    pending: str | None = None  # held: does not fit the protocol at its place (yet)
    rejected: list = field(default_factory=list)  # (StampedEvent, reason): final rejections committed now
    timeouts: int = 0  # decisions closed by the timeout rule in this call
    evicted: list = field(default_factory=list)  # (agent, stamp_ns) newly evicted


class Timeline:
    """The history around a BeliefTracker; ``tracker`` always holds the state after every entry."""

    def __init__(
        self,
        tracker: BeliefTracker,
        reorder_window_s: float = 0.1,
        decision_timeout_s: float = 10.0,
        max_agents: int = 8,
    ):
        self.tracker = tracker
        self.configure(reorder_window_s, decision_timeout_s, max_agents)
        self.horizon_ns: int | None = None
        self.duplicates = 0
        self.reorders = 0
        self.too_old = 0
        #: Largest stamp inserted so far (0 before any): the time of the state outputs describe.
        self.latest_stamp_ns = 0
        self._reset_history()

    def configure(self, reorder_window_s: float, decision_timeout_s: float, max_agents: int) -> None:
        if not reorder_window_s >= 0 or not decision_timeout_s >= 0 or max_agents < 1:
            raise ValueError("reorder_window_s, decision_timeout_s must be >= 0 and max_agents >= 1")
        self.window_ns = int(round(reorder_window_s * 1e9))
        self.timeout_ns = int(round(decision_timeout_s * 1e9))
        self.max_agents = int(max_agents)

    def _reset_history(self) -> None:
        self.fold = _Fold()
        self.entries: list[_Entry] = []
        self.keys: list[tuple] = []
        self._reported_evictions = 0

    def reset(self) -> None:
        """Back to the prior, history dropped; the horizon is kept (older stamps stay too old)."""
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
        return (self.tracker.snapshot(), self.fold)

    def _restore(self, snap: tuple) -> None:
        self.tracker.restore(snap[0])
        self.fold = snap[1]

    def _apply(self, se: StampedEvent) -> Outcome:
        """Apply one entry at the end of the fold; EventRejected leaves the caller to restore."""
        tr, fold, e = self.tracker, self.fold, se.event
        changed_trip = False
        if se.trip_id and se.trip_id != fold.trip_id:
            if se.trip_id in fold.ended_trips:
                raise EventRejected(f"trip {se.trip_id!r} already ended (trip {fold.trip_id!r} started since)")
            ended = fold.ended_trips | {fold.trip_id} if fold.trip_id else fold.ended_trips
            decisions, timeouts, last_timeout, evicted = fold.decisions, fold.timeouts, fold.last_timeout, fold.evicted
            tr.reset()
            self.fold = fold = _Fold()
            fold.ended_trips, fold.decisions, fold.trip_id = ended, decisions, se.trip_id
            fold.timeouts, fold.last_timeout, fold.evicted = timeouts, last_timeout, evicted
            fold.trips = len(ended) + 1
            changed_trip = True
        elif isinstance(e, (DecisionTimeout, Contributor, RobotAction, ScooterAction)):
            self.fold = fold = fold.copy()  # these change it; never mutate a stored snapshot's
        if isinstance(e, DecisionTimeout):
            if not tr.decision_open or fold.open_ns != e.opened_ns:
                raise EventRejected("void: the decision was closed in time")
            outcome = tr.close_unknown()
            fold.timeouts += 1
            fold.last_timeout = (
                f"decision {fold.decisions} (other road user {tr.agent or 'default'!r}, opened at "
                f"{e.opened_ns / 1e9:.3f} s) closed after {(se.stamp_ns - e.opened_ns) / 1e9:g} s "
                "without a scooter_action: action marginalised"
            )
            fold.open_ns = None
            return outcome
        if isinstance(e, (Contributor, RobotAction, ScooterAction)):
            if tr.decision_open and tr.agent is not None and se.agent_id != tr.agent:
                raise EventRejected(
                    f"names other road user {se.agent_id or 'default'!r} while the open decision "
                    f"concerns {tr.agent or 'default'!r}"
                )
            refocused = tr.agent is not None and tr.agent != se.agent_id
            tr.focus(se.agent_id)
            last_seen = dict(fold.last_seen)
            last_seen[se.agent_id] = se.stamp_ns
            fold.last_seen = last_seen
            outcome = tr.apply(e)
            self._evict(se.stamp_ns)
            if isinstance(e, Contributor) and e.who == "scooter":
                fold.decisions += 1
                fold.open_ns = se.stamp_ns
            elif isinstance(e, ScooterAction):
                fold.open_ns = None
            if refocused:  # the published wO is now another road user's
                outcome = Outcome(True, True)
        else:
            outcome = tr.apply(e)
        if changed_trip:
            outcome = Outcome(True, True)
        return outcome

    def _evict(self, stamp_ns: int) -> None:
        tr, fold = self.tracker, self.fold
        while len(tr.others) + 1 > self.max_agents:
            victim = min(tr.others, key=lambda a: (fold.last_seen.get(a, -1), a))
            tr.forget(victim)
            fold.last_seen = {k: v for k, v in fold.last_seen.items() if k != victim}
            fold.evicted = fold.evicted + ((victim, stamp_ns),)

    def _refold(self, start: int) -> None:
        """Re-apply entries[start:] from the state before entries[start]."""
        before = self.entries[start].before
        assert before is not None, "every retained entry records the state before it"
        self._restore(before)
        for entry in self.entries[start:]:
            entry.before = self._snapshot()
            try:
                self._apply(entry.event)
                entry.rejection = None
            except EventRejected as exc:
                self._restore(entry.before)
                entry.rejection = str(exc)

    # -- input --------------------------------------------------------------------------
    def insert(self, se: StampedEvent, now_ns: int) -> InsertResult:
        """Put ``se`` in its place in time; EventTooOld if it is before the horizon."""
        limit = now_ns - self.window_ns if self.horizon_ns is None else max(self.horizon_ns, now_ns - self.window_ns)
        if se.stamp_ns < limit:
            self.too_old += 1
            age = (now_ns - se.stamp_ns) / 1e9
            raise EventTooOld(
                f"stamped {age:.3f} s before now, older than the reorder window "
                f"({self.window_ns / 1e9:g} s): too late to put in order"
            )
        result = InsertResult()
        key = se.key()
        idx = bisect.bisect_left(self.keys, key)
        if idx < len(self.keys) and self.keys[idx] == key:
            self.duplicates += 1
            result.duplicate = True
            return result
        entry = self._place(se, key, idx, result)
        self.latest_stamp_ns = max(self.latest_stamp_ns, se.stamp_ns)
        self._advance(now_ns, result)
        result.pending = entry.rejection  # a timeout fired just now may have made it fit
        return result

    def advance(self, now_ns: int) -> InsertResult:
        """Let time pass with no input: decision timeouts fire, old entries are committed."""
        result = InsertResult()
        self._advance(now_ns, result)
        return result

    def _place(self, se: StampedEvent, key: tuple, idx: int, result: InsertResult) -> _Entry:
        before_belief, before_rec = self.tracker.belief, self._rec_signature()
        entry = _Entry(se, key)
        if idx == len(self.entries):
            entry.before = self._snapshot()
            try:
                result.outcome = self._apply(se)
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
            result.outcome = Outcome(
                not _same_belief(before_belief, self.tracker.belief), before_rec != self._rec_signature()
            )
        result.pending = entry.rejection
        return entry

    def _rec_signature(self) -> tuple:
        """What the recommendation is a function of (objective and cost aside): compared instead
        of computing it twice per rewind."""
        tr = self.tracker
        return (tr.belief.wt.tobytes(), tr.belief.wo.tobytes(), tr.intention, tr.phase, self.fold.decisions, tr.agent)

    def _advance(self, now_ns: int, result: InsertResult) -> None:
        # Timeouts first: their stamps are after the previous horizon (see module docstring).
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
            # DecisionTimeout is the timeline's own event (not in engine.events.Event); the agent is
            # the open decision's. Left for the timeline's owner to type (issue 13 lint landing).
            se = StampedEvent(
                stamp,
                DecisionTimeout(opened),  # type: ignore[arg-type]
                self.fold.trip_id,
                self.tracker.agent,  # type: ignore[arg-type]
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
            result.outcome = Outcome(
                result.outcome.belief_changed or sub.outcome.belief_changed,
                result.outcome.recommendation_due or sub.outcome.recommendation_due,
            )
            result.timeouts += self.fold.timeouts - before
            if self.fold.timeouts == before:
                break
        horizon = now_ns - self.window_ns
        if self.horizon_ns is None or horizon > self.horizon_ns:
            self.horizon_ns = horizon
        self._commit(result)

    def _commit(self, result: InsertResult) -> None:
        n = bisect.bisect_left(self.keys, (self.horizon_ns,))
        if n:
            for entry in self.entries[:n]:
                if entry.rejection is not None and not entry.rejection.startswith("void"):
                    result.rejected.append((entry.event, entry.rejection))
            del self.entries[:n]
            del self.keys[:n]
        evicted = self.fold.evicted
        if len(evicted) > self._reported_evictions:
            result.evicted.extend(evicted[self._reported_evictions :])
            self._reported_evictions = len(evicted)

    # -- persistence --------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything a restart needs to stay exact.

        Top level: the current state (what the outputs show).  ``timeline.base``: the state
        before the retained history, which a restart re-applies.
        """
        current = self.tracker.state_dict()
        if self.entries:
            before = self.entries[0].before
            assert before is not None, "every retained entry records the state before it"
            snap, fold = before
            live = self.tracker.snapshot()
            self.tracker.restore(snap)
            base = self.tracker.state_dict()
            self.tracker.restore(live)
        else:
            base, fold = current, self.fold
        return {
            **current,
            "timeline": {
                "base": base,
                "fold": fold.to_dict(),
                "horizon_ns": self.horizon_ns,
                "history": [e.event.to_dict() for e in self.entries],
                "duplicates": self.duplicates,
                "reorders": self.reorders,
                "too_old": self.too_old,
                "reported_evictions": self._reported_evictions,
                "latest_stamp_ns": self.latest_stamp_ns,
            },
        }

    def load_state(self, state: dict[str, Any], where: str = "checkpoint") -> None:
        """Restore base state and history, re-applying the history (exact); CheckpointError if bad."""
        doc = state.get("timeline")
        if doc is None:  # a checkpoint from before the timeline: its belief is the base
            self.tracker.load_state(state, where)
            self._reset_history()
            return
        if not isinstance(doc, dict) or not isinstance(doc.get("base"), dict):
            raise CheckpointError(f"{where}: malformed timeline (no base state)")
        self.tracker.load_state(doc["base"], where)
        self._reset_history()
        try:
            self.fold = _Fold.from_dict(doc["fold"])
            self.horizon_ns = None if doc["horizon_ns"] is None else int(doc["horizon_ns"])
            events = [StampedEvent.from_dict(d) for d in doc["history"]]
            self.duplicates, self.reorders = int(doc["duplicates"]), int(doc["reorders"])
            self.too_old, self._reported_evictions = int(doc["too_old"]), int(doc["reported_evictions"])
            self.latest_stamp_ns = int(doc["latest_stamp_ns"])
        except (KeyError, TypeError, ValueError) as exc:
            self.tracker.reset()
            self._reset_history()
            raise CheckpointError(f"{where}: malformed timeline ({exc.__class__.__name__}: {exc})") from None
        for se in sorted(events, key=StampedEvent.key):
            entry = _Entry(se, se.key())
            entry.before = self._snapshot()
            try:
                self._apply(se)
            except EventRejected as exc:
                self._restore(entry.before)
                entry.rejection = str(exc)
            self.entries.append(entry)
            self.keys.append(entry.key)


def _same_belief(a: Belief, b: Belief) -> bool:
    return a is b or (np.array_equal(a.wt, b.wt) and np.array_equal(a.wo, b.wo))
