"""How one stamped event changes the tracker and the fold state: trips, riders, decision
timeouts, the decisions and evictions counted (the rules of :mod:`.timeline`, applied at the end
of the fold), and the one interface riders plug in through (:class:`TripModels`).  Focusing a
named road user, applying the event and evicting beyond ``max_agents`` are the engine's
(``engine.event_run``), for a run of :func:`plain` events in one call.

:func:`apply_event` raises :class:`~..engine.tracker.EventRejected` when the event does not
fit; the timeline then restores the state before it (the tracker's and the agent tables'
changes are undone, the fold state returned is discarded).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

from ..engine.event_run import apply_run, road_user_label
from ..engine.events import SCOOTER, Contributor, DecisionTimeout, ScooterAction
from ..engine.kernels import CompiledModel
from ..engine.tracker import CHANGED_AND_DUE, BeliefTracker, EventRejected, Outcome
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


def plain(se: StampedEvent, fold: FoldState) -> bool:
    """Whether ``se`` is applied by the engine alone (``engine.event_run``): it starts no trip,
    fixes no rider, names no other rider and is not a decision timeout.  A run of plain entries
    leaves the fold's trip and rider as they are, so one test against the fold before the run
    holds for the whole run."""
    trip, rider = se.trip_id, se.rider_id
    return (
        (not trip or trip == fold.trip_id)
        and fold.rider_id is not None
        and (not rider or not fold.rider_id or rider == fold.rider_id)
        and type(se.event) is not DecisionTimeout
    )


def plain_events(entries: Sequence[Any], start: int, stop: int, fold: FoldState) -> list[StampedEvent]:
    """The events of the run of :func:`plain` entries (``records.Entry``) from ``start`` (at most
    ``stop``), all tested against ``fold`` (a run leaves its trip and rider as they are): one scan
    per run of a rewind, and what the engine is handed (``engine.event_run.apply_run``)."""
    trip_id, rider_id = fold.trip_id, fold.rider_id
    events: list[StampedEvent] = []
    if rider_id is None:
        return events
    add = events.append
    for entry in entries[start:stop]:
        se = entry.event
        trip = se.trip_id  # the current trip's, nearly always: one comparison
        if (trip != trip_id and trip) or (se.rider_id and rider_id and se.rider_id != rider_id):
            break
        if type(se.event) is DecisionTimeout:
            break
        add(se)
    return events


#: The plain events :func:`fold_after` may change the fold state for (besides one that evicted).
FOLD_EVENTS = frozenset({Contributor, ScooterAction})


def fold_after(fold: FoldState, se: StampedEvent, evicted: list[str] | None) -> FoldState:
    """The fold state after the plain event ``se`` was applied, having evicted ``evicted``: a
    scooter contributor opens decision ``decisions + 1``, a scooter action closes it (copied
    when it changes: a stored snapshot's is never mutated; ``last_seen`` is the engine's, journaled)."""
    e = se.event
    opens = type(e) is Contributor and e.who == SCOOTER  # a scooter contributor opens a decision
    closes = type(e) is ScooterAction
    if not (opens or closes or evicted):
        return fold
    fold = fold.copy()
    for victim in evicted or ():
        fold.evicted(victim, se.stamp_ns)
    if opens:
        fold.decisions += 1
        fold.open_ns = se.stamp_ns
    elif closes:
        fold.open_ns = None
    return fold


def apply_event(
    tr: BeliefTracker,
    fold: FoldState,
    se: StampedEvent,
    max_agents: int,
    models: TripModels | None = None,
    entries: Sequence[Any] = (),
) -> tuple[FoldState, Outcome]:
    """An event that is not :func:`plain`: (the fold state after ``se``, what it did);
    EventRejected if it does not fit.  ``entries``: the history ``se`` is applied in, for ``models``."""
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
    elif isinstance(e, DecisionTimeout):
        fold = fold.copy()  # it changes it; never mutate a stored snapshot's
    if isinstance(e, DecisionTimeout):
        return fold, _apply_timeout(tr, fold, se, e)
    done = apply_run(tr, fold.last_seen, (se,), max_agents)  # the engine's part, as for a plain event
    rejection = done.rejections[0]
    if rejection is not None:
        raise EventRejected(rejection)
    fold = fold_after(fold, se, done.evicted.get(0))
    return fold, CHANGED_AND_DUE if changed_trip else done.outcome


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
