"""The timeline's checkpoint form: :func:`to_dict` and the strict :func:`from_dict`, over a
:class:`~.records.History`.

A checkpoint is input like any other: a file can hold anything.  :func:`from_dict` checks
every field at every level (types, ranges, identities, bounded lengths, counters that agree,
stamps within ``max_future_s`` of the clock) before anything is committed, and raises only
:class:`~.checkpoint.CheckpointError` with one bounded line, whatever is wrong (a deeply
nested value, a wrong type anywhere, an exception of any kind while re-applying): the node's
restore path quarantines the file on it and starts from the prior.
"""

from __future__ import annotations

from typing import Any

from ..engine.checkpoint import CheckpointError
from ..engine.json_checks import count, is_int
from ..engine.kernels import CompiledModel
from ..engine.text_bounds import bounded
from .fold_path import append
from .fold_state import MAX_TRACKED_AGENTS, FoldState
from .records import MAX_HISTORY_ENTRIES, MAX_SCHEDULED_ENTRIES, Entry, History, RestoredTrip, Rules
from .stamped_event import MAX_STAMP_NS, StampedEvent

_COUNTERS = ("duplicates", "reorders", "too_old", "reported_evictions")
#: Most records a checkpoint's ``timeline.trip_models`` may hold: the rider layer's models of
#: the trips its history starts and its trip ends not written yet (``riders.trip_models.PINNED_TRIPS``
#: + ``riders.trip_writer.MAX_PENDING_TRIPS``).
MAX_TRIP_MODEL_ANSWERS = 64 + 16


def to_dict(h: History, rider_trip: dict[str, Any] | None = None) -> dict[str, Any]:
    """Everything a restart needs to stay exact.

    Top level: the current state (what the outputs show).  ``timeline.base``: the state
    before the retained history, which a restart re-applies; ``timeline.scheduled``: events
    stamped ahead of the clock, not applied yet.  ``rider_trip``: the rider layer's record of
    the base state's trip (``wbt_ros/riders/recording.py``), written as ``timeline.rider_trip``.
    """
    tracker = h.tracker
    current = tracker.state_dict()
    if h.entries:
        first = h.entries[0].before
        assert first is not None, "every retained entry records the state before it"
        base, fold_doc = tracker.state_dict(first.tracker), first.fold.to_dict(first.seen_mark)
    else:
        base, fold_doc = current, h.fold.to_dict()
    doc = {
        **current,
        "timeline": {
            "base": base,
            "fold": fold_doc,
            "horizon_ns": h.horizon_ns,
            "history": [e.event.to_dict() for e in h.entries],
            "scheduled": [e.event.to_dict() for e in h.scheduled],
            "duplicates": h.duplicates,
            "reorders": h.reorders,
            "too_old": h.too_old,
            "too_new": h.too_new,
            "reported_evictions": h.reported_evictions,
            "latest_stamp_ns": h.latest_stamp_ns,
        },
    }
    if rider_trip is not None:
        doc["timeline"]["rider_trip"] = rider_trip
    if h.models is not None:  # what a restart needs of the rider layer (node/rider_path.py)
        records = h.models.snapshot_records([e.event for e in h.entries], fold_doc["trip_id"])
        if records:
            doc["timeline"]["trip_models"] = records
    return doc


def from_dict(h: History, rules: Rules, state: Any, where: str, now_ns: int | None) -> History:
    """The history ``state`` describes, on ``h``'s tracker and trip models (see the module
    docstring); ``now_ns`` None or 0 (no clock yet) = the stamps are not checked against the
    clock.  CheckpointError (one line) whatever is wrong; the tracker is then in no defined
    state: the caller resets it."""
    try:
        return _load(h, rules, state, where, now_ns)
    except CheckpointError as exc:
        raise CheckpointError(bounded(exc)) from None
    except Exception as exc:  # noqa: BLE001 -- any fault of a file is a bad checkpoint, never a crash
        raise CheckpointError(f"{where}: malformed timeline ({exc.__class__.__name__}: {bounded(exc, 200)})") from None


def _load(h: History, rules: Rules, state: Any, where: str, now_ns: int | None) -> History:
    tracker = h.tracker
    if not isinstance(state, dict):
        raise CheckpointError(f"{where}: not a mapping")
    tracker.parse_state(state, where, MAX_TRACKED_AGENTS)  # the top level (current state) must be valid too
    doc = state.get("timeline")
    new = History(tracker, h.models, horizon_ns=h.horizon_ns, applied=h.applied)
    new.duplicates, new.reorders, new.too_old, new.too_new = h.duplicates, h.reorders, h.too_old, h.too_new
    if doc is None:  # a checkpoint from before the timeline: its belief is the base
        tracker.load_state(state, where, MAX_TRACKED_AGENTS)
        new.fold.rider_id = ""  # its trip has begun: no rider
        return new
    if not isinstance(doc, dict) or not isinstance(doc.get("base"), dict):
        raise CheckpointError(f"{where}: malformed timeline (no base state)")
    tracker.parse_state(doc["base"], f"{where}: timeline.base", MAX_TRACKED_AGENTS)
    try:
        fold = FoldState.from_dict(doc.get("fold"), MAX_TRACKED_AGENTS)
        history = _events(doc.get("history"), MAX_HISTORY_ENTRIES, "history")
        scheduled = _events(doc.get("scheduled", []), MAX_SCHEDULED_ENTRIES, "scheduled")
        counters = {name: count(doc.get(name), name) for name in _COUNTERS}
        too_new = count(doc.get("too_new", 0), "too_new")
        latest = count(doc.get("latest_stamp_ns"), "latest_stamp_ns")
        horizon = doc.get("horizon_ns")
        if horizon is not None and (not is_int(horizon) or not -MAX_STAMP_NS <= horizon <= MAX_STAMP_NS):
            raise ValueError(f"horizon_ns {horizon!r} is not a stamp")
        _check_times(rules.future_ns, fold, history, scheduled, latest, horizon, now_ns)
    except ValueError as exc:
        raise CheckpointError(f"{where}: malformed timeline ({bounded(exc, 300)})") from None
    compiled = _trip_model(h, fold, where)
    _recover_answers(h, doc.get("trip_models"), where)
    tracker.load_state(doc["base"], where, MAX_TRACKED_AGENTS)
    tracker.compiled = compiled
    new.fold, new.horizon_ns, new.latest_stamp_ns, new.too_new = fold, horizon, latest, too_new
    if h.models is not None:  # the rider layer checks it (riders/recording.py): the base state's trip, on this model
        h.models.restored_trip(RestoredTrip(doc.get("rider_trip"), fold.trip_id, fold.rider_id, compiled))
    new.duplicates, new.reorders, new.too_old = counters["duplicates"], counters["reorders"], counters["too_old"]
    _reapply(new, rules, history, scheduled)
    if counters["reported_evictions"] > new.fold.evictions:
        raise CheckpointError(f"{where}: reported_evictions is larger than the evictions in the timeline")
    new.reported_evictions = counters["reported_evictions"]
    return new


def _reapply(h: History, rules: Rules, history: list[StampedEvent], scheduled: list[StampedEvent]) -> None:
    """The checkpoint's history applied again in order (sorted and unique: checked), its
    scheduled events kept aside."""
    for se in history:
        entry = Entry(se, se.key(), restored=True)
        append(h, entry, rules.max_agents)
        h.entries.append(entry)
        h.keys.append(entry.key)
    for se in scheduled:
        h.scheduled.append(Entry(se, se.key(), restored=True))
        h.scheduled_keys.append(se.key())


def _trip_model(h: History, fold: FoldState, where: str) -> CompiledModel:
    """The model the base state's trip ran on: the population's, or the rider's rebuilt from
    what the checkpoint says it was built from (exact: not re-read from the rider store)."""
    if fold.trip_model is None:
        return h.tracker.population
    if h.models is None:
        raise CheckpointError(f"{where}: its trip ran on rider {fold.rider_id!r}'s model and rider_store is off")
    try:
        return h.models.rebuild(fold.rider_id or "", fold.trip_model)
    except ValueError as exc:
        raise CheckpointError(f"{where}: fold.trip_model: {bounded(exc, 300)}") from None


def _recover_answers(h: History, answers: Any, where: str) -> None:
    """Give the trip-model provider its records (the models the first run built for the trips
    the history starts, its trip ends not written yet) before the history is re-applied, so no
    model is built again from a rider store that has moved on since."""
    if answers is None:
        return
    if h.models is None:
        raise CheckpointError(f"{where}: its history starts trips on riders' models and rider_store is off")
    if not isinstance(answers, list) or len(answers) > MAX_TRIP_MODEL_ANSWERS:
        raise CheckpointError(f"{where}: timeline.trip_models is not a list of at most {MAX_TRIP_MODEL_ANSWERS}")
    for record in answers:
        try:
            h.models.recover(record)
        except ValueError as exc:
            raise CheckpointError(f"{where}: timeline.trip_models: {bounded(exc, 300)}") from None


def _events(raw: Any, limit: int, name: str) -> list[StampedEvent]:
    """Checked events in key order, no two the same; ValueError if not."""
    if not isinstance(raw, list) or len(raw) > limit:
        raise ValueError(f"{name} is not a list of at most {limit} events")
    events = sorted((StampedEvent.from_dict(d) for d in raw), key=StampedEvent.key)
    keys = [se.key() for se in events]
    if any(a == b for a, b in zip(keys, keys[1:])):
        raise ValueError(f"{name} holds the same event twice")
    return events


def _check_times(
    future_ns: int,
    fold: FoldState,
    history: list[StampedEvent],
    scheduled: list[StampedEvent],
    latest: int,
    horizon: int | None,
    now_ns: int | None,
) -> None:
    """Stamps that agree with each other and, when the clock is known, lie within max_future_s of it."""
    if history and latest < history[-1].stamp_ns:
        raise ValueError("latest_stamp_ns is before the last event of the history")
    if horizon is not None and history and history[0].stamp_ns < horizon:
        raise ValueError("a history event is stamped before the horizon (it should have been committed)")
    if history and scheduled and scheduled[0].key() <= history[-1].key():
        raise ValueError("a scheduled event is not after the history")
    if not now_ns:
        return
    limit = now_ns + future_ns
    stamps = [("latest_stamp_ns", latest), ("fold.open_ns", fold.open_ns or 0)]
    stamps += [("horizon_ns", horizon or 0)] + [(f"{se.event.__class__.__name__} entry", se.stamp_ns) for se in history]
    stamps += [(f"scheduled {se.event.__class__.__name__} entry", se.stamp_ns) for se in scheduled]
    stamps += [(f"last_seen of {a!r}", s) for a, s in fold.last_seen.items()]
    for what, stamp in stamps:
        if stamp > limit:
            raise ValueError(
                f"{what} stamped {(stamp - now_ns) / 1e9:.3f} s after now, beyond max_future_s ({future_ns / 1e9:g} s)"
            )


__all__ = ["from_dict", "to_dict"]
