"""The node's rider layer (issue 21): a rider's trips run on the rider's model, ended trips
update the rider store.  :class:`RiderLink` is the node's riders component
(``NodeState.riders``, shared by the plain and the lifecycle node through ``tracking.Tracking``):
it exists only when ``rider_store`` is set (:func:`start`); the maths is ROS-free in
``wbt_ros/riders``.

* **Rider id.**  ``rider_id`` (parameter) is the rider of every std_msgs input and of a typed
  event whose ``rider_id`` is empty (``input_path.InputPath``, with or without a store).  The
  engine fixes a trip's rider by its first event and rejects an event naming another within the trip.
* **Trip start** (``rider_store`` set): the engine asks :class:`~..riders.trip_models.RiderTripModels`
  for the trip's model when its first event is applied: the rider's posterior compiled, or
  the population's own model for a rider with no history (the outputs are then exactly
  today's).  Compiled on the executor: about a millisecond (benchmarks/bench_riders.py), so
  the first recommendation is not held back noticeably and no second code path (a worker
  compile with a population stand-in) is needed.
* **Trip end**: every timeline call returns the events it committed (past the reorder window:
  final; ``InsertResult.committed``), the input path hands them over (:meth:`RiderLink.record_committed`) and
  :class:`~..riders.recording.TripRecording` records them; when a
  committed event belongs to another trip (or rider), the recorded trip ended and goes to the
  :class:`~..riders.trip_writer.TripWriter` thread (bounded queue; the executor never waits).
  ``~/reset`` ends the trip at once (every retained event is final then: the history is dropped).
* **Restart**: the trip's rider and what its model was built from are in the checkpoint's
  fold (``fold.rider_id``, ``fold.trip_model``); the recording of the committed part of the
  trip is ``timeline.rider_trip`` (asked of :meth:`RiderLink.trip_record` when the timeline is
  written, handed back by :meth:`RiderLink.restored_trip` when it is read): a restart
  continues both exactly, without reading the store.
  A trip start made again at a restart (the snapshot's history re-applied, the journal
  replayed) gets the model the first run built: every model built is journalled
  (:meth:`RiderLink.take_journal`, before the call that asked) and the snapshot holds those of the
  trips its history starts (``timeline.trip_models``), so the store, which may hold trips
  written after that start, is not read for it.  Every trip end queued is journalled too
  (``trip_end``), and the snapshot holds those still waiting for the writer, with their counts:
  a restart queues again only the ends the store does not have (the writer adds a rider's
  trips in order, so its last trip id says which it has).  A trip without an id is written
  under one made of its rider and counts (``trip_writer.store_trip_id``).
* **Forget** (``wbt riders forget``): the store's forget ledger is checked at each trip start,
  each trip end and each diagnostics period (:mod:`.rider_forgets`, docs/riders.md).

Off (``rider_store`` empty) there is no component: no model provider (the timeline's
``TripModels`` is None), no diagnostics keys, no journal records, the checkpoint's form
unchanged, and the input path tests one ``None`` per timeline call, not per input.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from ..engine.checkpoint import one_line
from ..engine.kernels import CompiledModel
from ..riders.recording import TripRecording, ending_trip
from ..riders.rider_id import rider_id_problem
from ..riders.smoothing import smooth_trip
from ..riders.store import RiderStore, RiderStoreError
from ..riders.trip_models import CountsCache, RiderTripModels
from ..riders.trip_writer import EndedTrip, TripWriter, store_trip_id, trip_end_record
from ..timeline import Committed, Entry, RestoredTrip, StampedEvent
from .rider_forgets import RiderForgets

#: Seconds a trip start waits for a store locked by a write (beyond: the population model for
#: that trip, said in /diagnostics); the write itself is on the writer thread.
READ_BUSY_TIMEOUT_S = 0.05
#: Seconds shutdown waits for queued trip ends to be written.
CLOSE_TIMEOUT_S = 2.0
#: Trip-end records kept for the journal between two takes (more than a wake-up can end).
MAX_JOURNALLED_ENDS = 64
#: Seconds between two attempts to open a store that was locked or unreachable (at a trip
#: start, which then runs on the population model while it stays so).
REOPEN_EVERY_S = 5.0

#: ``log(level, line)`` (``"warning"``/``"info"``): where the riders component logs (``fault_log.node_log``).
Log = Callable[[str, str], None]


class RiderStartupError(RuntimeError):
    """The rider store cannot be used (one line)."""


class RiderLink:
    """The node's riders component (it exists only when ``rider_store`` is set, see
    :func:`start`): the trip models, the current trip's recording and the writer."""

    def __init__(self, values: dict[str, Any], population: CompiledModel, report: Any, log: Log | None = None) -> None:
        self.path: str = values["rider_store"]
        self.strength: float = values["rider_strength"]
        self.report = report
        self.models: RiderTripModels | None = None
        self.writer: TripWriter | None = None
        self.reader: RiderStore | None = None
        self.recording: TripRecording | None = None
        self.timeline: Any = None
        #: A checkpoint's record of its base state's trip, until it is needed (:meth:`_take_restored`).
        self._restored: RestoredTrip | None = None
        self.restore_line = ""
        self.log = log  # log(level, line) for the writer's failures (throttled there)
        self.unavailable = ""  # why the store could not be opened (retried), '' when open
        self._reopen_at = 0.0
        #: Trip ends to journal (``{"op": "trip_end", ...}``: the first run queued them for the store).
        self._end_journal: deque[dict[str, Any]] = deque(maxlen=MAX_JOURNALLED_ENDS)
        #: At a restart: the trip ends the journal says were queued, and those made again, held
        #: until :meth:`restore` asks the store which of them it already has.
        self._journalled_ends: set[tuple[str, str]] = set()
        self._held_ends: list[EndedTrip] = []
        #: The store's forgets as this node has seen them (docs/riders.md, "Forget in a running node").
        self.forgets = RiderForgets(log)
        if self.path:
            self._open(population)

    def _open(self, population: CompiledModel) -> None:
        """A store that is not one (schema, mode, kind) stops the start-up; one locked or
        unreachable does not: trips run on the population model and opening is retried."""
        self.reader, self.unavailable = None, ""
        self._try_reader()
        if self.unavailable.startswith("!"):
            raise RiderStartupError(f"parameter rider_store: {self.unavailable[1:]}")
        model = population.model
        cache = CountsCache(lambda rider: self._reader().counts(rider, model))
        self.models = RiderTripModels(population, self.strength, cache)
        self.writer = TripWriter(self.path, model, cache, log=self.log)

    def _try_reader(self) -> None:
        """Open the reader; on failure ``unavailable`` says why ('!' first: not transient)."""
        self._reopen_at = time.monotonic() + REOPEN_EVERY_S
        try:
            self.reader = RiderStore(self.path, busy_timeout_s=READ_BUSY_TIMEOUT_S, any_thread=True)
            self.unavailable = ""
        except RiderStoreError as exc:
            self.unavailable = ("" if exc.transient else "!") + str(exc)

    def _reader(self) -> RiderStore:
        """The open reader, opened again at most every :data:`REOPEN_EVERY_S`; RiderStoreError
        while it cannot be (the trip runs on the population model, said in diagnostics)."""
        if self.reader is None and time.monotonic() >= self._reopen_at:
            self._try_reader()
            if self.reader is not None and self.log is not None:
                self.log("info", f"rider store {self.path}: open now; riders' trips run on their models again")
        if self.reader is None:
            raise RiderStoreError(f"rider store unavailable ({self.unavailable.lstrip('!')}); retried", transient=True)
        return self.reader

    def attach(self, timeline: Any) -> None:
        """Make ``timeline`` run riders' trips on their models (its trip-model provider)."""
        if self.models is None:
            return
        self.timeline = timeline
        timeline.set_trip_models(self)

    # -- the engine's TripModels --------------------------------------------------------------
    def model_for(self, se: StampedEvent, fold: Any, entries: Sequence[Entry]) -> tuple[CompiledModel | None, Any]:
        """The model of the trip ``se`` starts (``fold``: the state before it; ``entries``: the
        history it is applied in)."""
        assert self.models is not None
        self._check_forgets()  # a forgotten rider's trip starts on the population model
        trip_id = se.trip_id or fold.trip_id
        self.forgets.trip_started(se.rider_id, trip_id)
        if (
            se.trip_id
            and se.trip_id != fold.trip_id
            and fold.rider_id == se.rider_id
            and not self.forgets.is_forgotten(fold.rider_id, fold.trip_id)  # its evidence is forgotten too
            and (self.forgets.live or not self.models.recovered_alone(se.rider_id, se.trip_id))
        ):
            return self.models.model_for(se.rider_id, se.trip_id, self._ending_trip(se, fold, entries))
        return self.models.model_for(se.rider_id, trip_id)

    def _check_forgets(self) -> None:
        """Drop what this node holds of riders forgotten in the store since the last check."""
        if self.models is not None and self.reader is not None:
            self._held_ends, self.recording = self.forgets.check(
                self.reader, self.models, self.writer, self._held_ends, self.recording
            )

    def rebuild(self, rider_id: str, doc: Any) -> CompiledModel:
        assert self.models is not None
        return self.models.rebuild(rider_id, doc)

    # -- restart exactness (the journal and the snapshot) --------------------------------------
    def take_journal(self) -> list[dict[str, Any]]:
        """The models built and trip ends queued since the last call, as journal records."""
        if self.models is None:
            return []
        records = [*self.models.take_journal(), *self._end_journal]
        self._end_journal.clear()
        return records

    def snapshot_records(self, history: list[StampedEvent], base_trip_id: str) -> list[dict[str, Any]]:
        """For a snapshot: the trip ends queued and not written yet (with their counts: the
        journal before the snapshot is gone), then the models of the trips ``history`` starts
        (``base_trip_id``: the trip of the state before it, the trip of an event naming none)."""
        assert self.models is not None
        ends = [] if self.writer is None else self.writer.waiting()
        records = [trip_end_record(e, with_counts=True) for e in ends]
        trips = {(se.rider_id, se.trip_id or base_trip_id) for se in history if se.rider_id}
        return records + self.models.answers_for(trips)

    def trip_record(self) -> dict[str, Any] | None:
        """The record of the committed part of the current trip, for a checkpoint (``timeline.rider_trip``)."""
        return None if self.recording is None else self.recording.to_dict()

    def restored_trip(self, trip: RestoredTrip) -> None:
        """A checkpoint's record of its base state's trip (kept until it is needed: a trip
        start while its history is re-applied, or :meth:`restore`)."""
        self._restored = trip

    def recover(self, record: Any) -> None:
        """A model the first run built or a trip end it queued (a journal or snapshot record);
        ValueError if malformed."""
        assert self.models is not None
        if isinstance(record, dict) and record.get("op") == "trip_end":
            fields = {"op", "rider_id", "trip_id"}
            if set(record) - {"counts", "trips"} != fields or not all(
                isinstance(record[k], str) and not rider_id_problem(record[k]) for k in ("rider_id", "trip_id")
            ):
                raise ValueError("not a trip_end record (op, rider_id, trip_id[, counts, trips])")
            if "counts" in record:  # a snapshot's: queued before it, perhaps never written
                counts = self.models.counts_of(record.get("counts"), record.get("trips"))
                self._held_ends.append(EndedTrip(record["rider_id"], record["trip_id"], counts))
            else:
                self._journalled_ends.add((record["rider_id"], record["trip_id"]))
            return
        self.models.recover(record)

    def _settle_held_ends(self) -> None:
        """At the end of a restart: of the trip ends made again that the first run had queued,
        queue those the store does not have yet.  The writer adds trips in order, so a rider's
        ends up to the store's last trip id are in it; later ones (killed before their write) are not."""
        held, self._held_ends, self._journalled_ends = self._held_ends, [], set()
        if not held or self.models is None:
            return
        last: dict[str, str | None] = {}
        for ended in held:
            if ended.rider_id not in last:
                try:  # a store still unavailable: all queued again (the store adds a trip id once)
                    last[ended.rider_id] = self._reader().last_trip_id(ended.rider_id, self.models.population.model)
                except (RiderStoreError, ValueError) as exc:
                    last[ended.rider_id] = None
                    self.restore_line = f"rider store: {one_line(exc)}; trip ends made again are queued again"
        for i, ended in enumerate(held):
            later = [e.trip_id for e in held[i:] if e.rider_id == ended.rider_id]
            if last[ended.rider_id] not in later:  # not written (the last written is before it, or none)
                self._queue(ended)

    def _ending_trip(self, se: StampedEvent, fold: Any, entries: Sequence[Entry]) -> tuple[Any, CompiledModel, Any]:
        """The same rider's trip that ends as ``se`` starts the next: (signature, its model, its
        evidence) from its final events (the recording) and those still in the reorder window
        before ``se`` -- exactly what the recording will hold once ``se`` is final."""
        self._take_restored()  # restoring a checkpoint: its record is needed before its history is re-applied
        rec = self.recording
        same = rec is not None and (rec.trip_id, rec.rider_id) == (fold.trip_id, fold.rider_id)
        recorded = rec.replayed() if rec is not None and same else []
        return ending_trip(recorded, fold, self.timeline.tracker.compiled, self.report, entries, se.key())

    # -- recording --------------------------------------------------------------------------
    def record_committed(self, committed: tuple[Committed, ...]) -> None:
        """Events a timeline call made final (``InsertResult.committed``, in order; executor thread)."""
        for se, fold, compiled in committed:
            rider = fold.rider_id or ""
            rec = self.recording
            if rec is None or rec.trip_id != fold.trip_id or rec.rider_id != rider:
                self._finish()
                if rider and self.forgets.skip_recording(rider, fold.trip_id):
                    continue  # a trip of a rider forgotten since it started: never recorded
                rec = self.recording = TripRecording(fold.trip_id, rider, compiled, self.report)
            rec.apply(se.event)

    def _finish(self) -> None:
        rec, self.recording = self.recording, None
        if rec is None or not rec.rider_id or self.writer is None:
            return
        self._check_forgets()
        if self.forgets.end_dropped(rec.rider_id, rec.trip_id):
            return
        trip = rec.trip()
        if trip.steps and self.models is not None:
            counts = smooth_trip(rec.compiled, trip).counts  # here: the next trips' models count it at once
            trip_id = store_trip_id(rec.trip_id, rec.rider_id, counts.to_vector())
            started_at = self.forgets.started_at(rec.rider_id, rec.trip_id)
            ended = EndedTrip(rec.rider_id, trip_id, counts, started_at=started_at)
            if (ended.rider_id, ended.trip_id) in self._journalled_ends:  # a restart made it again
                self._held_ends.append(ended)
                return
            self._end_journal.append(trip_end_record(ended))
            self._queue(ended)

    def _queue(self, ended: EndedTrip) -> None:
        """Count ``ended`` in the rider's next models at once, and give it to the writer."""
        assert self.models is not None and self.writer is not None
        seq = self.models.cache.add_pending(ended.rider_id, ended.counts)
        if not self.writer.submit(dataclasses.replace(ended, seq=seq)) and seq is not None:
            self.models.cache.written(ended.rider_id, seq, False)  # dropped: not in the store, not counted

    def end_trip_now(self, timeline: Any) -> None:
        """Before ``timeline.reset()``: every retained event is final now; the trip ends."""
        if self.models is None:
            return
        self.record_committed(timeline.final_now())
        self._finish()

    def restore(self, timeline: Any, restored: bool) -> str:
        """After the checkpoint was read (``restored``: and accepted): continue its trip's
        recording; '' or one line to log."""
        if self.models is None:  # rider_store off: nothing was attached, nothing to continue
            return ""
        if not restored:  # quarantined or none: what a half-read checkpoint left is dropped
            self._restored, self.recording, self.restore_line = None, None, ""
            self._held_ends, self._journalled_ends = [], set()
            self.forgets.go_live()
            return ""
        self._take_restored()
        self._settle_held_ends()
        self.forgets.go_live()  # what the restart made again started at an unknown generation:
        self._check_forgets()  # of a rider ever forgotten, it is dropped (docs/riders.md)
        self.take_journal()  # made again by the restore itself: the journal already holds those calls
        line, self.restore_line = self.restore_line, ""
        return line

    def _take_restored(self) -> None:
        restored, self._restored = self._restored, None
        if self.models is None or restored is None or restored.doc is None:
            return
        doc, trip_id, rider_id, compiled = restored
        try:
            self.recording = TripRecording.from_dict(doc, trip_id, rider_id or "", compiled, self.report)
        except Exception as exc:  # noqa: BLE001 -- a bad record loses this trip's update, not the belief
            self.recording = None
            self.restore_line = (
                f"rider store: the checkpoint's trip record is unusable ({one_line(exc)}); this trip is not recorded"
            )

    def status(self) -> dict[str, Any]:
        if self.writer is None or self.models is None:
            return {}
        w = self.writer
        return {
            "rider_store": self.path,
            "rider_trips_recorded": w.written,
            "rider_trip_ends_pending": w.pending,
            "rider_write_failures": w.failed + w.dropped,
            "rider_trips_forgotten": w.forgotten + self.forgets.dropped,
            "rider_last_error": w.last_error
            or (f"rider store unavailable: {self.unavailable}" if self.unavailable else "")
            or self.models.cache.last_error
            or "none",
            "rider_model_compile_ms": round(self.models.last_compile_s * 1e3, 3),
        }

    def problem(self) -> str | None:
        """What /diagnostics reports as WARN about the rider store (None: nothing)."""
        if self.models is None:
            return None
        self._check_forgets()  # so a forget takes effect within a diagnostics period
        if self.unavailable:  # retried here too (at most every REOPEN_EVERY_S), not only at a trip start
            try:
                self._reader()
            except RiderStoreError:
                pass
        if self.unavailable:
            return f"rider store unavailable, trips on the population model: {self.unavailable.lstrip('!')}"
        if self.writer is not None and self.writer.retrying:
            return f"rider store: a trip end retried {self.writer.retrying} time(s): {self.writer.last_error}"
        return None

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close(CLOSE_TIMEOUT_S)
            self.writer = None
        if self.reader is not None:
            self.reader.close()
            self.reader = None


def start(values: dict[str, Any], population: CompiledModel, report: Any, log: Log | None = None) -> RiderLink | None:
    """The riders component of a node whose parameters are ``values``: None when
    ``rider_store`` is empty (then nothing rider-related runs on any input).
    RiderStartupError when the store cannot be used; one locked or unreachable is logged
    (``log``) and its trips run on the population model until it can be opened."""
    if not values["rider_store"]:
        return None
    link = RiderLink(values, population, report, log)
    if link.unavailable and log is not None:
        log(
            "warning",
            f"rider_store {values['rider_store']}: {link.unavailable}; riders' trips run on the "
            f"population model until it can be opened (retried every {REOPEN_EVERY_S:g} s at a trip start)",
        )
    return link
