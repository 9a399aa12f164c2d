"""The timeline's checkpoint form: :func:`state_dict` and the strict :func:`load_state`.

A checkpoint is input like any other: a file can hold anything.  :func:`load_state` checks
every field at every level (types, ranges, identities, bounded lengths, counters that agree,
stamps within ``max_future_s`` of the clock) before anything is committed, and raises only
:class:`~.checkpoint.CheckpointError` with one bounded line, whatever is wrong (a deeply
nested value, a wrong type anywhere, an exception of any kind while re-applying): the node's
restore path quarantines the file on it and starts from the prior.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .checkpoint import CheckpointError
from .fold_state import MAX_TRACKED_AGENTS, FoldState
from .json_checks import count, is_int
from .stamped_event import MAX_STAMP_NS, StampedEvent
from .text_bounds import bounded
from .tracker import EventRejected

if TYPE_CHECKING:
    from .timeline import Timeline

_COUNTERS = ("duplicates", "reorders", "too_old", "reported_evictions")
#: Most records a checkpoint's ``timeline.trip_models`` may hold: the rider layer's models of
#: the trips its history starts and its trip ends not written yet (``riders.trip_models.PINNED_TRIPS``
#: + ``riders.trip_writer.MAX_PENDING_TRIPS``).
MAX_TRIP_MODEL_ANSWERS = 64 + 16


def state_dict(tl: Timeline) -> dict[str, Any]:
    """Everything a restart needs to stay exact.

    Top level: the current state (what the outputs show).  ``timeline.base``: the state
    before the retained history, which a restart re-applies; ``timeline.scheduled``: events
    stamped ahead of the clock, not applied yet.
    """
    current = tl.tracker.state_dict()
    if tl.entries:
        before = tl.entries[0].before
        assert before is not None, "every retained entry records the state before it"
        snap, fold, fold_mark = before
        base, fold_doc = tl.tracker.state_dict(snap), fold.to_dict(fold_mark)
    else:
        base, fold_doc = current, tl.fold.to_dict()
    doc = {
        **current,
        "timeline": {
            "base": base,
            "fold": fold_doc,
            "horizon_ns": tl.horizon_ns,
            "history": [e.event.to_dict() for e in tl.entries],
            "scheduled": [e.event.to_dict() for e in tl.scheduled],
            "duplicates": tl.duplicates,
            "reorders": tl.reorders,
            "too_old": tl.too_old,
            "too_new": tl.too_new,
            "reported_evictions": tl._reported_evictions,
            "latest_stamp_ns": tl.latest_stamp_ns,
        },
    }
    if tl.rider_trip is not None:  # the node's record of the base state's trip (wbt_ros/riders/recording.py)
        doc["timeline"]["rider_trip"] = tl.rider_trip.to_dict()
    snapshot_records = getattr(tl.trip_models, "snapshot_records", None)
    if snapshot_records is not None:  # what a restart needs of the rider layer (node/rider_path.py)
        records = snapshot_records([e.event for e in tl.entries], fold_doc["trip_id"])
        if records:
            doc["timeline"]["trip_models"] = records
    return doc


def load_state(tl: Timeline, state: Any, where: str, now_ns: int | None) -> None:
    """Restore ``tl`` from ``state`` (see the module docstring); ``now_ns`` None or 0 (no clock
    yet) = the stamps are not checked against the clock."""
    try:
        _load(tl, state, where, now_ns)
    except CheckpointError as exc:
        tl.reset()
        raise CheckpointError(bounded(exc)) from None
    except Exception as exc:  # noqa: BLE001 -- any fault of a file is a bad checkpoint, never a crash
        tl.reset()
        raise CheckpointError(f"{where}: malformed timeline ({exc.__class__.__name__}: {bounded(exc, 200)})") from None


def _load(tl: Timeline, state: Any, where: str, now_ns: int | None) -> None:
    from .timeline import MAX_HISTORY_ENTRIES, MAX_SCHEDULED_ENTRIES
    from .timeline_entries import _Entry

    if not isinstance(state, dict):
        raise CheckpointError(f"{where}: not a mapping")
    tl.tracker.parse_state(state, where, MAX_TRACKED_AGENTS)  # the top level (current state) must be valid too
    doc = state.get("timeline")
    if doc is None:  # a checkpoint from before the timeline: its belief is the base
        tl.tracker.load_state(state, where, MAX_TRACKED_AGENTS)
        tl._reset_history()
        tl.fold.rider_id = ""  # its trip has begun: no rider
        return
    if not isinstance(doc, dict) or not isinstance(doc.get("base"), dict):
        raise CheckpointError(f"{where}: malformed timeline (no base state)")
    tl.tracker.parse_state(doc["base"], f"{where}: timeline.base", MAX_TRACKED_AGENTS)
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
        _check_times(tl, fold, history, scheduled, latest, horizon, now_ns)
    except ValueError as exc:
        raise CheckpointError(f"{where}: malformed timeline ({bounded(exc, 300)})") from None
    compiled = _trip_model(tl, fold, where)
    _recover_answers(tl, doc.get("trip_models"), where)
    tl.tracker.load_state(doc["base"], where, MAX_TRACKED_AGENTS)
    tl.tracker.compiled = compiled
    tl._reset_history()
    tl.fold, tl.horizon_ns, tl.latest_stamp_ns, tl.too_new = fold, horizon, latest, too_new
    # the node checks it (riders/recording.py): the record of the base state's trip, on this model
    tl.restored_rider_trip = (doc.get("rider_trip"), fold.trip_id, fold.rider_id, compiled)
    tl.duplicates, tl.reorders, tl.too_old = counters["duplicates"], counters["reorders"], counters["too_old"]
    for se in history:  # sorted and unique (checked)
        entry = _Entry(se, se.key(), restored=True)
        entry.before = tl._snapshot()
        try:
            tl._apply(se)
        except EventRejected as exc:
            tl._restore(entry.before)
            entry.rejection = str(exc)
        tl.entries.append(entry)
        tl.keys.append(entry.key)
    for se in scheduled:
        tl.scheduled.append(_Entry(se, se.key(), restored=True))
        tl.scheduled_keys.append(se.key())
    if counters["reported_evictions"] > tl.fold.evictions:
        raise CheckpointError(f"{where}: reported_evictions is larger than the evictions in the timeline")
    tl._reported_evictions = counters["reported_evictions"]


def _trip_model(tl: Timeline, fold: FoldState, where: str) -> Any:
    """The model the base state's trip ran on: the population's, or the rider's rebuilt from
    what the checkpoint says it was built from (exact: not re-read from the rider store)."""
    if fold.trip_model is None:
        return tl.tracker.population
    if tl.trip_models is None:
        raise CheckpointError(f"{where}: its trip ran on rider {fold.rider_id!r}'s model and rider_store is off")
    try:
        return tl.trip_models.rebuild(fold.rider_id, fold.trip_model)
    except ValueError as exc:
        raise CheckpointError(f"{where}: fold.trip_model: {bounded(exc, 300)}") from None


def _recover_answers(tl: Timeline, answers: Any, where: str) -> None:
    """Give the trip-model provider its records (the models the first run built for the trips
    the history starts, its trip ends not written yet) before the history is re-applied, so no
    model is built again from a rider store that has moved on since."""
    if answers is None:
        return
    recover = getattr(tl.trip_models, "recover", None)
    if recover is None:
        raise CheckpointError(f"{where}: its history starts trips on riders' models and rider_store is off")
    if not isinstance(answers, list) or len(answers) > MAX_TRIP_MODEL_ANSWERS:
        raise CheckpointError(f"{where}: timeline.trip_models is not a list of at most {MAX_TRIP_MODEL_ANSWERS}")
    for record in answers:
        try:
            recover(record)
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
    tl: Timeline,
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
    limit = now_ns + tl.future_ns
    stamps = [("latest_stamp_ns", latest), ("fold.open_ns", fold.open_ns or 0)]
    stamps += [("horizon_ns", horizon or 0)] + [(f"{se.event.__class__.__name__} entry", se.stamp_ns) for se in history]
    stamps += [(f"scheduled {se.event.__class__.__name__} entry", se.stamp_ns) for se in scheduled]
    stamps += [(f"last_seen of {a!r}", s) for a, s in fold.last_seen.items()]
    for what, stamp in stamps:
        if stamp > limit:
            raise ValueError(
                f"{what} stamped {(stamp - now_ns) / 1e9:.3f} s after now, "
                f"beyond max_future_s ({tl.future_ns / 1e9:g} s)"
            )


__all__ = ["load_state", "state_dict"]
