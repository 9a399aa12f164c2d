"""How one stamped event changes the tracker and the fold state: trips, named road users,
eviction, decision timeouts (the rules of :mod:`.timeline`, applied at the end of the fold),
and the one interface riders plug in through (:class:`TripModels`).

:func:`apply_event` raises :class:`~..engine.tracker.EventRejected` when the event does not
fit; the timeline then restores the state before it (the tracker's and the agent tables'
changes are undone, the fold state returned is discarded).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

from ..engine.events import Contributor, DecisionTimeout, RobotAction, ScooterAction
from ..engine.kernels import CompiledModel
from ..engine.tracker import BeliefTracker, EventRejected, Outcome
from .fold_state import FoldState
from .stamped_event import StampedEvent


class TripModels(Protocol):
    """The rider layer as the timeline sees it (``wbt_ros/node/rider_path.py``'s ``RiderLink``),
    given to ``Timeline`` explicitly (its constructor or ``set_trip_models``); None = riders off,
    every trip on the tracker's own model and the checkpoint without rider fields.

    ``model_for(se, fold, entries)``: the model a trip runs on, (its compiled model or None =
    the population's, a JSON document of what it was built from); called when a trip's first
    event ``se`` is applied, with the fold state before it (the ending trip's) and the history's
    entries (``records.Entry``; those before ``se`` hold the state before each), and again
    whenever a rewind re-applies it: it must answer as a function of the events before ``se``,
    never of when it is asked.  ``rebuild`` turns the document back into the model (a restart).

    The checkpoint's rider fields (``timeline.state``): ``trip_record()`` the record of the
    committed part of the current trip (``timeline.rider_trip``, None = none);
    ``snapshot_records(history, base_trip_id)`` what a restart needs besides
    (``timeline.trip_models``); at a restore, ``recover(record)`` gets each of those back and
    ``restored_trip(trip)`` the checkpoint's trip record, both before the history is
    re-applied.  The timeline never tells it what was committed: that comes back in
    ``InsertResult.committed`` for the node to hand over (``record_committed``), as the
    journal replay does (``durable/timeline_log.py``); ``end_trip_now(timeline)`` ends the
    current trip before a ``~/reset`` (every retained event is final then).

    Riders off is ``None`` (no implementation walked on every call): the timeline and the
    journal replay test for it once per call."""

    def model_for(
        self, se: StampedEvent, fold: FoldState, entries: Sequence[Any]
    ) -> tuple[CompiledModel | None, Any]: ...

    def rebuild(self, rider_id: str, doc: Any) -> CompiledModel: ...

    def trip_record(self) -> dict[str, Any] | None: ...

    def snapshot_records(self, history: list[StampedEvent], base_trip_id: str) -> list[dict[str, Any]]: ...

    def recover(self, record: Any) -> None: ...

    def restored_trip(self, trip: Any) -> None: ...

    def record_committed(self, committed: tuple[Any, ...]) -> None: ...

    def end_trip_now(self, timeline: Any) -> None: ...


def apply_event(
    tr: BeliefTracker,
    fold: FoldState,
    se: StampedEvent,
    max_agents: int,
    models: TripModels | None = None,
    entries: Sequence[Any] = (),
) -> tuple[FoldState, Outcome]:
    """(the fold state after ``se``, what it did); EventRejected if it does not fit.
    ``entries``: the history ``se`` is applied in, for ``models``."""
    e = se.event
    changed_trip = False
    if se.trip_id and se.trip_id != fold.trip_id:
        if se.trip_id in fold.ended_trips:
            raise EventRejected(f"trip {se.trip_id!r} already ended (trip {fold.trip_id!r} started since)")
        compiled, doc = models.model_for(se, fold, entries) if models and se.rider_id else (None, None)
        tr.reset(compiled)
        fold = fold.next_trip(se.trip_id, se.rider_id, doc)
        changed_trip = True
    elif fold.rider_id is None:  # the first event of a trip with no id yet (start-up, ~/reset) fixes its rider
        fold = fold.copy()
        fold.rider_id = se.rider_id
        if models and se.rider_id:
            compiled, fold.trip_model = models.model_for(se, fold, entries)
            if compiled is not None:
                tr.reset(compiled)  # nothing of this trip applied yet: its prior, on the rider's model
                changed_trip = True
    elif se.rider_id and fold.rider_id and se.rider_id != fold.rider_id:
        raise EventRejected(f"names rider {se.rider_id!r} in trip {fold.trip_id!r} of rider {fold.rider_id!r}")
    elif isinstance(e, (DecisionTimeout, Contributor, RobotAction, ScooterAction)):
        fold = fold.copy()  # these change it; never mutate a stored snapshot's
    if isinstance(e, DecisionTimeout):
        return fold, _apply_timeout(tr, fold, se, e)
    if isinstance(e, (Contributor, RobotAction, ScooterAction)):
        outcome = _apply_named(tr, fold, se, max_agents)
    else:
        outcome = tr.apply(e)
    return fold, Outcome(True, True) if changed_trip else outcome


def road_user_label(agent_id: str | None) -> str:
    """An other road user as a person reads it: its id quoted; the default one (id ``''``, as
    the Recommendation and BeliefState messages carry it) as ``'' (the default)``, the way
    ``/diagnostics`` and ``wbt node status`` show it too."""
    return repr(agent_id) if agent_id else "'' (the default)"


def _apply_timeout(tr: BeliefTracker, fold: FoldState, se: StampedEvent, e: DecisionTimeout) -> Outcome:
    if not tr.decision_open or fold.open_ns != e.opened_ns:
        raise EventRejected("void: the decision was closed in time")
    outcome = tr.close_unknown()
    fold.timeouts += 1
    fold.last_timeout = (
        f"decision {fold.decisions} (other road user {road_user_label(tr.agent)}, opened at "
        f"{e.opened_ns / 1e9:.3f} s) closed after {(se.stamp_ns - e.opened_ns) / 1e9:g} s "
        "without a scooter_action: action marginalised"
    )
    fold.open_ns = None
    return outcome


def _apply_named(tr: BeliefTracker, fold: FoldState, se: StampedEvent, max_agents: int) -> Outcome:
    """An event that names an other road user: focus it, apply, evict beyond ``max_agents``."""
    e = se.event
    assert isinstance(e, (Contributor, RobotAction, ScooterAction))
    if tr.decision_open and tr.agent is not None and se.agent_id != tr.agent:
        raise EventRejected(
            f"names other road user {road_user_label(se.agent_id)} while the open decision "
            f"concerns {road_user_label(tr.agent)}"
        )
    refocused = tr.agent is not None and tr.agent != se.agent_id
    tr.focus(se.agent_id)  # in place (journaled): a rejection is undone by the caller's restore
    outcome = tr.apply(e)
    fold.last_seen[se.agent_id] = se.stamp_ns
    _evict(tr, fold, se.stamp_ns, max_agents)
    if isinstance(e, Contributor) and e.who == "scooter":
        fold.decisions += 1
        fold.open_ns = se.stamp_ns
    elif isinstance(e, ScooterAction):
        fold.open_ns = None
    return Outcome(True, True) if refocused else outcome  # refocused: the published wO is another's


def _evict(tr: BeliefTracker, fold: FoldState, stamp_ns: int, max_agents: int) -> None:
    """Forget the least recently seen (by stamp; ties by id) beyond ``max_agents``: a scan of the
    tracked road users, only when a new one arrives with the table full."""
    while len(tr.others) + 1 > max_agents:
        victim = min(tr.others, key=lambda a: (fold.last_seen.get(a, -1), a))
        tr.forget(victim)
        fold.last_seen.pop(victim, None)
        fold.evicted(victim, stamp_ns)
