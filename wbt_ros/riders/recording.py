"""The evidence of the current trip as the node records it: final events only, restorable.

The node feeds :class:`TripRecording` every event once the timeline has *committed* it (older
than the reorder window: no late event can rewind it), in the order applied, so what is
recorded is exactly what the tracker applied, never a state a rewind later undid.  Its
:meth:`~TripRecording.to_dict` goes into the checkpoint (``timeline.rider_trip``): the trip,
its rider and the events in a compact form (a few bytes each; the trip's model is the
checkpoint's base state's, ``fold.trip_model``), so a restart continues the recording
exactly; :meth:`TripRecording.from_dict` checks every field.

Bound: a trip's first :data:`MAX_RECORDED_EVENTS` events are its evidence (later ones are
applied to the belief but not recorded: ``truncated``), which bounds the checkpoint's share.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..engine.events import Contributor, DecisionTimeout, RiderIntention, RiderReport, RobotAction, ScooterAction
from ..engine.kernels import CompiledModel
from ..engine.report_likelihood import ReportLikelihood
from .rider_id import rider_id_problem
from .session import TripRecorder
from .trip import Trip

#: Events of one trip recorded for personalisation (about 10 bytes each in the checkpoint).
MAX_RECORDED_EVENTS = 2000


def _compact(event: Any) -> list | None:
    if isinstance(event, RobotAction):
        return ["robot", int(event.action)]
    if isinstance(event, ScooterAction):
        return ["scooter", int(event.action)]
    if isinstance(event, RiderIntention):
        return ["intention", int(event.intention)]
    if isinstance(event, RiderReport):
        return ["report", event.wellbeing, event.trust]
    if isinstance(event, DecisionTimeout):
        return ["timeout", int(event.opened_ns)]
    return None  # a contributor: the recorder needs none


def _event(item: Any) -> Any:
    """The engine event of a compact item; ValueError if it is not one."""
    if not isinstance(item, list) or not item or not isinstance(item[0], str):
        raise ValueError("an event is a list [kind, ...]")
    kind, args = item[0], item[1:]
    if kind in ("robot", "scooter", "intention"):
        if len(args) != 1 or isinstance(args[0], bool) or args[0] not in (0, 1):
            raise ValueError(f"{kind} event needs one 0/1 value")
        return {"robot": RobotAction, "scooter": ScooterAction, "intention": RiderIntention}[kind](args[0])
    if kind == "report":
        ok = len(args) == 2 and all(
            v is None or (not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and 1 <= v <= 7)
            for v in args
        )
        if not ok or args == [None, None]:
            raise ValueError("report event needs [wellbeing, trust], each None or in [1, 7], not both None")
        return RiderReport(*args)
    if kind == "timeout" and len(args) == 1 and isinstance(args[0], int) and not isinstance(args[0], bool):
        return DecisionTimeout(args[0])
    raise ValueError(f"unknown event kind {kind[:20]!r}")


class TripRecording:
    """One trip's committed evidence: ``trip_id``, ``rider_id`` ("" = no rider: nothing is
    recorded) and the ``compiled`` model it ran on."""

    def __init__(
        self, trip_id: str, rider_id: str, compiled: CompiledModel, report: ReportLikelihood | None = None
    ) -> None:
        self.trip_id, self.rider_id, self.compiled = trip_id, rider_id, compiled
        self.recorder = TripRecorder(report)
        self.events: list[list] = []
        self.truncated = False

    def apply(self, event: Any) -> None:
        if not self.rider_id or isinstance(event, Contributor):
            return
        if len(self.events) >= MAX_RECORDED_EVENTS:
            self.truncated = True
            return
        item = _compact(event)
        if item is not None:
            self.recorder.apply(event)
            self.events.append(item)

    def trip(self) -> Trip:
        return self.recorder.trip()

    def to_dict(self) -> dict[str, Any]:
        return {
            "trip_id": self.trip_id,
            "rider_id": self.rider_id,
            "events": list(self.events),  # a copy: the checkpoint may be written on another thread
            "truncated": self.truncated,
        }

    @classmethod
    def from_dict(
        cls, d: Any, trip_id: str, rider_id: str, compiled: CompiledModel, report: ReportLikelihood | None = None
    ) -> TripRecording:
        """The recording of :meth:`to_dict` of trip ``trip_id`` of ``rider_id`` (the checkpoint's
        base state's, on ``compiled``), every field checked; ValueError (one line) if malformed."""
        if not isinstance(d, dict) or set(d) != {"trip_id", "rider_id", "events", "truncated"}:
            raise ValueError("rider_trip is not a mapping of trip_id, rider_id, events, truncated")
        if (d["trip_id"], d["rider_id"]) != (trip_id, rider_id):
            raise ValueError("rider_trip is not the record of the checkpoint's trip")
        for name in ("trip_id", "rider_id"):
            problem = rider_id_problem(d[name], name) if d[name] != "" else None
            if problem:
                raise ValueError(problem)
        events, truncated = d["events"], d["truncated"]
        if not isinstance(events, list) or len(events) > MAX_RECORDED_EVENTS or not isinstance(truncated, bool):
            raise ValueError(f"rider_trip.events is not a list of at most {MAX_RECORDED_EVENTS} events")
        rec = cls(trip_id, rider_id, compiled, report)
        for item in events:
            rec.apply(_event(item))
        rec.truncated = truncated
        return rec

    def replayed(self) -> list[Any]:
        """The engine events recorded, in order (to record them again, e.g. with more after them)."""
        return [_event(item) for item in self.events]


def ending_trip(
    recorded: Sequence[Any], fold: Any, compiled: Any, report: Any, entries: Sequence[Any], key: Any
) -> tuple[Any, Any, Any]:
    """The trip that ends as the event of ``key`` starts the same rider's next: (signature, its
    model ``compiled``, its evidence) from its final events ``recorded`` and those still in the
    reorder window before ``key`` (``entries``: the timeline's, each holding the state before
    it; ``fold``: the state before the event) -- exactly what its recording will hold once the
    event is final (``node/rider_path.py``)."""
    ending = TripRecording(fold.trip_id, fold.rider_id, compiled, report)
    for event in recorded:
        ending.apply(event)
    for i, entry in enumerate(entries):
        if entry.key >= key:
            break
        state = entries[i + 1].before if i + 1 < len(entries) else None
        after = fold if state is None else state.fold
        if entry.rejection is None and (after.trip_id, after.rider_id) == (fold.trip_id, fold.rider_id):
            ending.apply(entry.event.event)
    # the signature is the evidence itself, not where the commit boundary cuts it: the same
    # when a restart re-applies the event from a snapshot taken after more of the trip was committed
    evidence = tuple(tuple(item) for item in ending.events)
    return (fold.trip_id, compiled.fingerprint, evidence, ending.truncated), compiled, ending.trip()
