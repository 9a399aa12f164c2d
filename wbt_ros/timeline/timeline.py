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
  = the current trip's); an event naming another rider within the trip is rejected.  With a
  trip-model provider (:class:`~.fold_rules.TripModels`, given to the constructor or
  :meth:`Timeline.set_trip_models`), a trip of a rider runs on the model it answers (the
  rider's personalised CPDs); None = every trip on the tracker's own model.  The timeline
  never calls the node: what it commits comes back in ``InsertResult.committed``.
* **Agents.**  Each event that names an agent (contributor, other's action, scooter action)
  focuses that agent's wO; at most ``max_agents`` are tracked, the least recently seen (by
  stamp) being evicted first (never the focused one).  Per-agent state is changed in place and
  rewound (``agent_table``), never copied per event.

Every input goes in through one path, a batch (:mod:`.insertion`, with its exactness
contract): :meth:`Timeline.insert` is a batch of one, :meth:`Timeline.insert_batch` a
wake-up's inputs with one rewind, :meth:`Timeline.advance` a batch of none.

The data are named records (:mod:`.records`: :class:`~.records.History`, entries and the
state before each, results); every helper is a function over them: the fold
(:mod:`.fold_path`), the rewind a batch puts off (:mod:`.rewind`), the commit
(:mod:`.commit`: ``Committed`` records, rejections reported, journals trimmed), persistence
(:mod:`.state`, strict).  :class:`Timeline` holds one History and its Rules and offers the
methods the node and the tests use.  The stamped event and its checked JSON form are in
:mod:`.stamped_event`; the fold's own state in :mod:`.fold_state`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..engine.checkpoint import CheckpointError
from ..engine.tracker import BeliefTracker
from ..engine.tracker_outputs import OutputRequest, outputs_of
from .commit import committed_records
from .fold_rules import TripModels
from .fold_state import FoldState
from .insertion import advance, insert_batch, insert_one, outputs_record
from .records import BatchResult, Committed, Entry, History, InsertResult, Outputs, Rules
from .stamped_event import StampedEvent
from .state import from_dict, to_dict

#: Default bound on how far ahead of the receiver's clock a stamp may be (s): see docs/node.md.
DEFAULT_MAX_FUTURE_S = 0.5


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
        trip_models: TripModels | None = None,
    ):
        self.rules = Rules(0, 0, 1, int(round(DEFAULT_MAX_FUTURE_S * 1e9)))
        self.configure(reorder_window_s, decision_timeout_s, max_agents, max_future_s)
        self.history = History(tracker, trip_models)
        #: Clock reading (ns) a checkpoint is checked against by :meth:`load_state` when it is
        #: not given one (the node sets it before restoring); None = not checked.
        self.restore_now_ns: int | None = None

    def configure(
        self, reorder_window_s: float, decision_timeout_s: float, max_agents: int, max_future_s: float | None = None
    ) -> None:
        """Change the rules (``max_future_s`` None = keep it)."""
        if max_future_s is None:
            max_future_s = self.rules.future_ns / 1e9
        if not reorder_window_s >= 0 or not decision_timeout_s >= 0 or max_agents < 1 or not max_future_s >= 0:
            raise ValueError("reorder_window_s, decision_timeout_s, max_future_s must be >= 0 and max_agents >= 1")
        self.rules = Rules(
            int(round(reorder_window_s * 1e9)),
            int(round(decision_timeout_s * 1e9)),
            int(max_agents),
            int(round(max_future_s * 1e9)),
        )

    def set_trip_models(self, trip_models: TripModels | None) -> None:
        """The rider layer's trip-model provider (None = riders off)."""
        self.history.models = trip_models

    def reset(self) -> None:
        """Back to the prior; every stamp-derived state dropped (history, scheduled events,
        trip, decisions, last seen, latest stamp).  The horizon is the clock's, not the
        stamps': it is kept (older stamps stay too old), as are the counters."""
        h = self.history
        h.tracker.reset()
        self.history = History(
            h.tracker, h.models, horizon_ns=h.horizon_ns, applied=h.applied, duplicates=h.duplicates,
            reorders=h.reorders, too_old=h.too_old, too_new=h.too_new,
        )  # fmt: skip

    # -- input (one path: a batch, insertion.py) ------------------------------------------
    def insert(self, se: StampedEvent, now_ns: int) -> InsertResult:
        """Put ``se`` in its place in time (a batch of one); EventTooOld / EventTooNew outside
        the window / bound, EventRejected when too many are stamped ahead of the clock."""
        return insert_one(self.history, self.rules, se, now_ns)

    def insert_batch(
        self, items: Sequence[tuple[StampedEvent, int]], request: OutputRequest | None = None
    ) -> BatchResult:
        """One wake-up's inputs, one rewind for the batch, the outputs reported once (merged);
        with ``request``, the outputs the batch made due are read too (``BatchResult.outputs``,
        as :meth:`outputs` would read them right after)."""
        return insert_batch(self.history, self.rules, items, request)

    def advance(self, now_ns: int) -> InsertResult:
        """Let time pass with no input: scheduled events come due, decision timeouts fire,
        old entries are committed."""
        return advance(self.history, self.rules, now_ns)

    def final_now(self) -> tuple[Committed, ...]:
        """The applied entries of the history as :class:`~.records.Committed` records, as if
        the horizon passed them all (``~/reset``: every retained event is final; nothing is changed)."""
        return committed_records(self.history, len(self.history.entries))

    # -- persistence (state.py) -------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything a restart needs to stay exact (see :func:`.state.to_dict`); the rider
        layer's record of the base state's trip is asked of the trip-model provider."""
        models = self.history.models
        return to_dict(self.history, None if models is None else models.trip_record())

    def load_state(self, state: dict[str, Any], where: str = "checkpoint", now_ns: int | None = None) -> None:
        """Restore base state and history, re-applying the history (exact).

        Strict: every field at every level is checked (types, ranges, identities, stamps within
        ``max_future_s`` of ``now_ns``, or of :attr:`restore_now_ns` when not given); anything
        wrong raises :class:`~..engine.checkpoint.CheckpointError` with one line, and the
        timeline is then back at the prior with no history."""
        clock = self.restore_now_ns if now_ns is None else now_ns
        try:
            self.history = from_dict(self.history, self.rules, state, where, clock)
        except CheckpointError:
            self.reset()
            raise

    # -- queries ------------------------------------------------------------------------------
    def outputs(self, recommend: bool, summary: bool, marginals: bool, others: bool) -> Outputs:
        """Everything the node publishes of the current state, in one call (only what is asked
        for is computed: ``engine.tracker_outputs``)."""
        return outputs_record(self.history, outputs_of(self.history.tracker, recommend, summary, marginals, others))

    @property
    def tracker(self) -> BeliefTracker:
        return self.history.tracker

    @property
    def trip_models(self) -> TripModels | None:
        return self.history.models

    @property
    def fold(self) -> FoldState:
        return self.history.fold

    @property
    def entries(self) -> list[Entry]:
        return self.history.entries

    @property
    def scheduled(self) -> list[Entry]:
        return self.history.scheduled

    @property
    def horizon_ns(self) -> int | None:
        return self.history.horizon_ns

    @horizon_ns.setter
    def horizon_ns(self, value: int | None) -> None:
        self.history.horizon_ns = value

    @property
    def latest_stamp_ns(self) -> int:
        """Largest stamp applied (0 before any): the time of the state the outputs describe."""
        return self.history.latest_stamp_ns

    @property
    def duplicates(self) -> int:
        return self.history.duplicates

    @property
    def reorders(self) -> int:
        return self.history.reorders

    @property
    def too_old(self) -> int:
        return self.history.too_old

    @property
    def too_new(self) -> int:
        return self.history.too_new

    @property
    def applied(self) -> int:
        """Entries applied by this object, appended or re-applied: the work of the rewinds."""
        return self.history.applied

    @property
    def window_ns(self) -> int:
        return self.rules.window_ns

    @property
    def timeout_ns(self) -> int:
        return self.rules.timeout_ns

    @property
    def max_agents(self) -> int:
        return self.rules.max_agents

    @property
    def future_ns(self) -> int:
        return self.rules.future_ns

    @property
    def trip_id(self) -> str:
        return self.history.fold.trip_id

    @property
    def decision_id(self) -> int:
        """Id of the open (or the last) decision; 0 before the first."""
        return self.history.fold.decisions

    @property
    def pending(self) -> int:
        return sum(1 for e in self.history.entries if e.rejection is not None and not e.rejection.startswith("void"))

    def last_seen(self) -> dict[str, int]:
        return dict(self.history.fold.last_seen)
